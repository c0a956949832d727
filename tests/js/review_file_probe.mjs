// The review page opened as a file (no server), in headless Chromium: the list and marks work, the player says it
// needs --serve, and "Save review.json…" downloads the marks (the File System Access API's dialog cannot be
// driven headless, so it is taken away to exercise the download every other browser gets).
//
//   node tests/js/review_file_probe.mjs FILE_URL LINE_ID OUT_DIR [CHROMIUM]
//
// It sorts the list by duration both ways and filters it by "adiós", flags LINE_ID with a note, then with the keys
// approves the line above it (↑, A).
// Prints JSON: {"errors", "byDuration", "byDurationDown", "filtered" (the rows' ids), "keyed": the line the keys approved, "playerMessage", "saveState", "download": the saved
// file's text}.
import { readFile } from "node:fs/promises";
import { chromium } from "playwright-core";

const [url, lineId, outDir, executablePath = "/usr/bin/chromium"] = process.argv.slice(2);
const browser = await chromium.launch({ executablePath, args: ["--no-sandbox"] });
const errors = [];
try {
  const page = await browser.newPage({ acceptDownloads: true, viewport: { width: 1400, height: 1000 } });
  page.on("console", (message) => { if (message.type() === "error") errors.push(`console: ${message.text()}`); });
  page.on("pageerror", (error) => errors.push(`page: ${error.message}`));
  await page.goto(url, { waitUntil: "load" });
  await page.evaluate(() => { delete window.showSaveFilePicker; });
  const rows = () => page.$$eval("#lines tbody tr", (trs) => trs.map((tr) => tr.dataset.id));
  await page.click('th[data-key="duration"]');  // sort by duration, then the other way
  const byDuration = await rows();
  await page.click('th[data-key="duration"]');
  const byDurationDown = await rows();
  await page.click('th[data-key="rank"]');
  await page.fill("#search", "adiós");
  const filtered = await rows();
  await page.fill("#search", "");
  await page.click(`#lines tbody tr[data-id="${lineId}"]`);
  await page.fill("#note", "too fast");
  await page.click("#flag");
  await page.keyboard.press("ArrowUp");  // the keys: the line above, approved
  await page.keyboard.press("a");
  const keyed = await page.evaluate(() => window.reviewApp.selected().id);
  const playerMessage = await page.textContent("#player-message");
  const [download] = await Promise.all([page.waitForEvent("download"), page.click("#save-file")]);
  await download.saveAs(`${outDir}/review.json`);
  await page.waitForFunction(() => /review\.json written/.test(document.getElementById("save-state").textContent));
  const saveState = await page.textContent("#save-state");
  process.stdout.write(JSON.stringify({ errors, byDuration, byDurationDown, filtered, keyed, playerMessage, saveState, download: await readFile(`${outDir}/review.json`, "utf8") }));
} finally {
  await browser.close();
}
