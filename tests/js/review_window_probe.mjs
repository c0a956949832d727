// A long bake's review page opened as a file, in headless Chromium: a line selected far below the rows shown comes
// in a window of its own after a spacer, and the rows between fill in as they are stepped into or scrolled through.
//
//   node tests/js/review_window_probe.mjs FILE_URL DEEP_ID [CHROMIUM]
//
// Prints JSON: {"errors", "deep" (after DEEP_ID is selected: its row's index among the listed lines, the rows in the
// table, whether a spacer is there, whether the row is in view), "up" (the line ArrowUp then selects and the rows),
// "ids" (every row's id once the page is scrolled from the top to the end), "gap" (whether a spacer is left)}.
import { launch, watchedPage } from "./review_browser.mjs";

const [url, deepId, executablePath = "/usr/bin/chromium"] = process.argv.slice(2);
const browser = await launch(executablePath);
const errors = [];
try {
  const page = await watchedPage(browser, errors);
  await page.goto(url, { waitUntil: "load" });
  const table = () => page.evaluate(() => {
    const rows = [...document.querySelectorAll("#lines tbody tr")];
    const selected = document.querySelector("#lines tbody tr.selected");
    const box = selected?.getBoundingClientRect();
    return { rows: rows.filter((tr) => !tr.classList.contains("gap")).length, spacer: rows.some((tr) => tr.classList.contains("gap")),
             selected: selected?.dataset.id || null, inView: !!box && box.top >= 0 && box.bottom <= window.innerHeight,
             position: window.reviewApp.state.position.get(window.reviewApp.state.selected) };
  });
  await page.evaluate((id) => window.reviewApp.select(id), deepId);
  const deep = await table();
  await page.evaluate(() => document.activeElement.blur());
  await page.keyboard.press("ArrowUp");
  const up = await table();
  // from the top to the end, a screen at a time: the rows come in order, the spacer's fill as it comes into view
  await page.evaluate(() => window.scrollTo(0, 0));
  for (let k = 0; k < 400; k++) {
    const done = await page.evaluate(() => {
      window.scrollBy(0, window.innerHeight * 0.9);
      return window.innerHeight + window.scrollY >= document.body.scrollHeight - 2 && document.getElementById("more").hidden;
    });
    await page.waitForTimeout(30);
    if (done) break;
  }
  const ids = await page.$$eval("#lines tbody tr:not(.gap)", (trs) => trs.map((tr) => tr.dataset.id));
  const gap = await page.$$eval("#lines tbody tr.gap", (trs) => trs.length > 0);
  console.log(JSON.stringify({ errors, deep, up, ids, gap }));
} finally {
  await browser.close();
}
