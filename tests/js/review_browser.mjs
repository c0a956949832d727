// What the review page's long-bake probes share: headless Chromium, and pages whose console errors and uncaught
// exceptions go to one list the probe prints.
import { chromium } from "playwright-core";

export function launch(executablePath) {
  return chromium.launch({ executablePath, args: ["--no-sandbox"] });
}

export async function watchedPage(browser, errors, options = {}) {
  const page = await browser.newPage({ viewport: { width: 1400, height: 1000 }, ...options });
  page.on("console", (message) => { if (message.type() === "error") errors.push(`console: ${message.text()}`); });
  page.on("pageerror", (error) => errors.push(`page: ${error.message}`));
  return page;
}
