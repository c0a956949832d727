// A long bake's review page opened as a file, in headless Chromium: the table lists its first rows and grows as it
// is scrolled, and sorting, filtering, selecting and the arrow keys reach every line.
//
//   node tests/js/review_long_probe.mjs FILE_URL DEEP_ID QUERY [CHROMIUM]
//
// Prints JSON: {"errors", "first" (rows at load), "more" (the note below them), "scrolled" (rows after scrolling to the
// end twice), "tallRows" (rows at load in a 16,000-px window), "sortedFirst" and "sortedRows" (by line, descending), "broad" (rows for a filter
// every line meets), "filtered" (the rows' ids for QUERY), "cleared" (rows once the filter is
// cleared), "deep" (DEEP_ID
// selected: whether its row is there and the only selected one), "marked" (after A on it: the rows, its badge, the
// selected rows, whether the view moved), "stepped" (the line ArrowDown selects after it)}.
import { launch, watchedPage } from "./review_browser.mjs";

const [url, deepId, query, executablePath = "/usr/bin/chromium"] = process.argv.slice(2);
const browser = await launch(executablePath);
const errors = [];
try {
  const page = await watchedPage(browser, errors);
  await page.goto(url, { waitUntil: "load" });
  const count = () => page.$$eval("#lines tbody tr", (trs) => trs.length);
  const first = await count();
  const more = await page.textContent("#more");
  for (let k = 0; k < 2; k++) {  // the end of the table comes into view: the next rows follow
    const before = await count();
    await page.evaluate(() => window.scrollTo(0, document.body.scrollHeight));
    await page.waitForFunction((n) => document.querySelectorAll("#lines tbody tr").length > n, before, { timeout: 10000 });
  }
  const scrolled = await count();
  await page.evaluate(() => window.scrollTo(0, 0));
  await page.click('th[data-key="id"]');
  await page.click('th[data-key="id"]');  // descending
  const sortedFirst = await page.$eval("#lines tbody tr", (tr) => tr.dataset.id);
  const sortedRows = await count();
  await page.fill("#search", "l0");  // every line: from the top, though the selected one (the worst) is near the end
  const broad = await count();
  await page.fill("#search", query);
  const filtered = await page.$$eval("#lines tbody tr", (trs) => trs.map((tr) => tr.dataset.id));
  await page.fill("#search", "");
  const cleared = await count();
  await page.evaluate((id) => window.reviewApp.select(id), deepId);
  const deep = await page.evaluate((id) => ({
    present: !!document.querySelector(`#lines tbody tr[data-id="${id}"]`),
    selected: [...document.querySelectorAll("#lines tbody tr.selected")].map((tr) => tr.dataset.id),
  }), deepId);
  await page.evaluate(() => document.activeElement.blur());  // the keys work when no field has the focus
  const scrollY = await page.evaluate(() => window.scrollY);
  const rowsBefore = await count();
  await page.keyboard.press("a");  // approved where it is: its row changes, the rows and the view stay
  const marked = await page.evaluate((id) => ({
    rows: document.querySelectorAll("#lines tbody tr").length,
    badge: document.querySelector(`#lines tbody tr[data-id="${id}"] .badge`)?.textContent || null,
    selected: [...document.querySelectorAll("#lines tbody tr.selected")].map((tr) => tr.dataset.id),
    kept: window.scrollY,
  }), deepId);
  marked.moved = marked.kept !== scrollY;
  marked.rows = marked.rows === rowsBefore && rowsBefore >= 350 ? "kept" : `${rowsBefore} → ${marked.rows}`;
  delete marked.kept;
  await page.keyboard.press("ArrowDown");
  const stepped = await page.evaluate(() => window.reviewApp.selected().id);
  // a window taller than the first rows: they grow until the end is out of reach, not once
  const tall = await browser.newPage({ viewport: { width: 1400, height: 16000 } });
  await tall.goto(url, { waitUntil: "load" });
  await tall.waitForFunction(() => document.getElementById("more").hidden, null, { timeout: 10000 }).catch(() => {});
  const tallRows = await tall.$$eval("#lines tbody tr", (trs) => trs.length);
  console.log(JSON.stringify({ errors, first, more, scrolled, tallRows, sortedFirst, sortedRows, broad, filtered, cleared, deep, marked, stepped }));
} finally {
  await browser.close();
}
