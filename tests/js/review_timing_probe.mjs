// The review page's speed in headless Chromium (benchmarks/review.py): wall milliseconds, as Playwright sees them, to
// load the page, sort it by duration, filter it, clear the filter, step ten lines down from the first row, and then,
// sorted by id, step down from that line where the new order puts it (its rows rendered down to it).
//
//   node tests/js/review_timing_probe.mjs FILE_URL QUERY [CHROMIUM]
//
// Prints JSON: {"load", "sort", "filter", "clear", "step", "jump" (ms), "rows" (at load), "filtered" (rows for QUERY),
// "deep" (the row the jump reached), "errors"}.
import { launch, watchedPage } from "./review_browser.mjs";

const [url, query, executablePath = "/usr/bin/chromium"] = process.argv.slice(2);
const browser = await launch(executablePath);
const errors = [];
try {
  const page = await watchedPage(browser, errors);
  const rows = () => page.$$eval("#lines tbody tr", (trs) => trs.length);
  const timed = async (action) => { const started = Date.now(); await action(); return Date.now() - started; };
  const load = await timed(() => page.goto(url, { waitUntil: "load" }));
  const shown = await rows();
  const sort = await timed(() => page.click('th[data-key="duration"]'));
  const filter = await timed(() => page.fill("#search", query));
  const filtered = await rows();
  const clear = await timed(() => page.fill("#search", ""));
  await page.click("#lines tbody tr");  // the first row: then ten lines down with the keys
  const step = await timed(async () => { for (let k = 0; k < 10; k++) await page.keyboard.press("ArrowDown"); });
  await page.click('th[data-key="id"]');
  if (await page.evaluate(() => window.reviewApp.state.position.get(window.reviewApp.state.selected)) < 1000) {
    await page.click('th[data-key="id"]');  // the other way round: the line deep in the list, below its rendered rows
  }
  const jump = await timed(() => page.keyboard.press("ArrowDown"));
  const deep = await page.evaluate(() => window.reviewApp.state.position.get(window.reviewApp.state.selected));  // in the list
  console.log(JSON.stringify({ load, sort, filter, clear, step, jump, rows: shown, filtered, deep, errors }));
} finally {
  await browser.close();
}
