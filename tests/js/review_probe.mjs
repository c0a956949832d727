// Drive a bake's review page in headless Chromium (Debian's, through playwright-core) as a reviewer would.
//
//   node tests/js/review_probe.mjs URL LINE_ID OUT_DIR [CHROMIUM]
//
// Loads URL (the page `assetgen review BAKE --serve` prints), waits for the player, reads the 3D view's pixels,
// picks LINE_ID in the list, presses play and samples the player up to five times while it plays (clip time, audio
// time, morph influences, each read in an animation frame after the player posed the head), pauses, steps two
// frames on and one back, scrubs to 0.5 s, loops across the clip's end (sampling each), flags the line with a
// note and waits for the page to say it saved. Writes OUT_DIR/review.png (the page as it loaded)
// and OUT_DIR/review-flagged.png. Prints JSON: {"errors": [console errors, page errors, failed requests],
// "coverage", "samples": [{wall (the page's clock, s), time, audioTime, influences, names, ...}], "paused", "stepped",
// "steppedBack", "scrubbed", "looped" (one sample each), "saveState", "mark", "lineFiles" (the line GLBs the page
// fetched, by id), "first" (the line the page opened on)}.
import { chromium } from "playwright-core";

const [url, lineId, outDir, executablePath = "/usr/bin/chromium"] = process.argv.slice(2);
if (!url || !lineId || !outDir) {
  process.stderr.write("usage: node review_probe.mjs URL LINE_ID OUT_DIR [CHROMIUM]\n");
  process.exit(2);
}

const browser = await chromium.launch({
  executablePath,
  args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--autoplay-policy=no-user-gesture-required",
         "--disable-gpu-sandbox"],
});
const errors = [];
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 1000 } });
  page.on("console", (message) => { if (message.type() === "error") errors.push(`console: ${message.text()}`); });
  page.on("pageerror", (error) => errors.push(`page: ${error.message}`));
  page.on("requestfailed", (request) => errors.push(`request: ${request.url()} ${request.failure()?.errorText}`));
  page.on("response", (response) => { if (response.status() >= 400) errors.push(`response: ${response.url()} ${response.status()}`); });
  const lineFiles = [];  // the line GLBs the page fetched (a shared clip file reads each clip's keys from one)
  page.on("request", (request) => {
    const match = new URL(request.url()).pathname.match(/\/lines\/[^/]+\/([^/]+)\.glb$/);
    if (match) lineFiles.push(decodeURIComponent(match[1]));
  });

  await page.goto(url, { waitUntil: "load" });
  await page.waitForFunction(() => window.reviewPlayer && window.reviewPlayer.ready(), null, { timeout: 60000 });
  await page.waitForTimeout(300);  // a few frames rendered
  const coverage = await page.evaluate(() => window.reviewPlayer.coverage());
  const first = await page.evaluate(() => window.reviewApp.state.selected);  // the line the page opened on
  await page.screenshot({ path: `${outDir}/review.png` });

  await page.click(`#lines tbody tr[data-id="${lineId}"]`);
  await page.waitForFunction((id) => window.reviewPlayer.ready() && window.reviewApp.selected()?.id === id, lineId, { timeout: 30000 });
  await page.waitForFunction(async () => (await window.reviewPlayer.sample()).line === window.reviewApp.selected().id, null,
                             { timeout: 30000 });
  await page.click("#play");
  await page.waitForFunction(async () => { const s = await window.reviewPlayer.sample(); return s.playing && s.time > 0.05; }, null,
                             { timeout: 30000 });
  const samples = [];
  for (let i = 0; i < 5; i++) {  // five while it plays (fewer when a loaded machine reaches the clip's end first)
    const sample = await page.evaluate(() => window.reviewPlayer.sample());
    if (!sample.playing) break;
    samples.push(sample);
    await page.waitForTimeout(150);
  }
  await page.click("#play");  // pause
  const paused = await page.evaluate(() => window.reviewPlayer.sample());
  await page.click("#next-frame");
  await page.click("#next-frame");
  const stepped = await page.evaluate(() => window.reviewPlayer.sample());
  await page.click("#prev-frame");
  const steppedBack = await page.evaluate(() => window.reviewPlayer.sample());
  await page.$eval("#scrub", (el) => { el.value = "0.5"; el.dispatchEvent(new Event("input")); });
  const scrubbed = await page.evaluate(() => window.reviewPlayer.sample());
  await page.check("#loop");  // play across the end: it starts again
  await page.$eval("#scrub", (el, t) => { el.value = String(t); el.dispatchEvent(new Event("input")); }, paused.duration - 0.1);
  await page.click("#play");
  await page.waitForTimeout(500);
  const looped = await page.evaluate(() => window.reviewPlayer.sample());
  await page.click("#play");  // pause
  await page.uncheck("#loop");
  await page.fill("#note", "jaw opens late on the second sentence");
  await page.click("#flag");
  await page.waitForFunction(() => /saved to review\.json/.test(document.getElementById("save-state").textContent), null,
                             { timeout: 10000 });
  const saveState = await page.textContent("#save-state");
  const mark = await page.textContent(`#lines tbody tr[data-id="${lineId}"] td:last-child`);
  await page.screenshot({ path: `${outDir}/review-flagged.png` });
  process.stdout.write(JSON.stringify({ errors, coverage, samples, paused, stepped, steppedBack, scrubbed, looped, saveState, mark,
                                        lineFiles, first }));
} finally {
  await browser.close();
}
