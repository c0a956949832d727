// What the browser probes serve from disk (page.route): a file where it lies, under /fs/, so the buffers it
// references by URI (a bake's ../../heads/NAME.bin) resolve beside it; and tests/js/node_modules/ for the page's modules.
import { readFile } from "node:fs/promises";
import path from "node:path";

export const fsUrl = (file) => `/fs${path.resolve(file).split(path.sep).map(encodeURIComponent).join("/")}`;

// Fulfils `route` from disk when `pathname` is under /fs/ or /node_modules/ (404 when the file is not there);
// false for any other path, which the probe answers itself.
export async function fromDisk(route, pathname, here) {
  const where = pathname.startsWith("/fs/") ? decodeURIComponent(pathname.slice(3))
    : pathname.startsWith("/node_modules/") ? path.join(here, decodeURIComponent(pathname)) : null;
  if (where === null) return false;
  const contentType = /\.m?js$/.test(where) ? "text/javascript" : where.endsWith(".glb") ? "model/gltf-binary" : "application/octet-stream";
  try {
    await route.fulfill({ contentType, body: await readFile(where) });
  } catch {
    await route.fulfill({ status: 404, body: "" });
  }
  return true;
}
