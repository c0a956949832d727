// Load a .glb with Babylon.js (@babylonjs/core + @babylonjs/loaders) in headless Chromium (Debian's, through
// playwright-core) and report what a Babylon app plays.
//
//   node tests/js/babylon_probe.mjs FILE.glb t1 t2 ... [--chromium PATH]
//
// The page is served from memory (page.route): Babylon's ES modules from tests/js/node_modules through an import map,
// the file, and three.js's vendored meshoptimizer decoder as Babylon's MeshoptCompression decoder (Babylon would fetch
// its own from a CDN), so an EXT_meshopt_compression file loads offline. The first animation group is stopped and,
// for each time, put at that time (goToFrame at the loader's 60 frames a second, the values applied at once).
// Prints JSON: {"errors": [page and console errors], "animations": [names], "meshes": {mesh name: {"names": [morph
// target names], "values": [[influences] per time]}}, "materials": [names], "textures": [{"name", "ready", "width",
// "height"}], "extensions": the file's extensionsUsed}.
import { readFile } from "node:fs/promises";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";
import { fromDisk, fsUrl } from "./disk_routes.mjs";

const args = process.argv.slice(2);
let executablePath = "/usr/bin/chromium";
const at = args.indexOf("--chromium");
if (at >= 0) [executablePath] = args.splice(at, 2).slice(1);
const [file, ...times] = args;
if (!file) {
  process.stderr.write("usage: node babylon_probe.mjs FILE.glb [t1 t2 ...] [--chromium PATH]\n");
  process.exit(2);
}
const here = path.dirname(fileURLToPath(import.meta.url));
const ORIGIN = "http://assetgen.test";
const FILE_URL = fsUrl(file); // where it lies: the buffers it references by URI resolve beside it

const PAGE = `<!doctype html><html><body><canvas id="c" width="256" height="256"></canvas>
<script type="importmap">{"imports": {"@babylonjs/core/": "/node_modules/@babylonjs/core/",
                                       "@babylonjs/loaders/": "/node_modules/@babylonjs/loaders/"}}</script>
<script type="module">
import { Engine } from "@babylonjs/core/Engines/engine.js";
import { Scene } from "@babylonjs/core/scene.js";
import { SceneLoader } from "@babylonjs/core/Loading/sceneLoader.js";
import { MeshoptCompression } from "@babylonjs/core/Meshes/Compression/meshoptCompression.js";
import "@babylonjs/core/Helpers/sceneHelpers.js";
import "@babylonjs/core/Animations/animatable.js";
import "@babylonjs/loaders/glTF/index.js";
MeshoptCompression.Configuration = { decoder: { url: "${ORIGIN}/meshopt_decoder.js" } };
window.probe = async (times) => {
  const engine = new Engine(document.getElementById("c"), true, { preserveDrawingBuffer: true });
  const scene = new Scene(engine);
  const result = await SceneLoader.ImportMeshAsync("", "${ORIGIN}${FILE_URL.slice(0, FILE_URL.lastIndexOf("/") + 1)}", "${FILE_URL.slice(FILE_URL.lastIndexOf("/") + 1)}", scene);
  scene.createDefaultCameraOrLight(true, true, true);
  await scene.whenReadyAsync();
  const groups = scene.animationGroups;
  groups.forEach((g) => g.stop());
  const morphed = scene.meshes.filter((m) => m.morphTargetManager && m.morphTargetManager.numTargets > 0);
  const meshes = {};
  for (const m of morphed) {
    const manager = m.morphTargetManager;
    meshes[m.name] = { names: Array.from({ length: manager.numTargets }, (_, i) => manager.getTarget(i).name), values: [] };
  }
  const group = groups[0];
  for (const t of times) {
    if (group) {
      group.start(false, 1.0);
      group.pause();
      group.goToFrame(t * 60);
    }
    for (const m of morphed) {
      const manager = m.morphTargetManager;
      meshes[m.name].values.push(Array.from({ length: manager.numTargets }, (_, i) => manager.getTarget(i).influence));
    }
  }
  scene.render();
  return {
    animations: groups.map((g) => g.name),
    meshes,
    materials: scene.materials.filter((m) => m.name !== "default material").map((m) => m.name),
    textures: scene.textures.filter((t) => t.getClassName() === "Texture").map((t) => ({ name: t.name, ready: t.isReady(),
      width: t.getSize().width, height: t.getSize().height })),
  };
};
window.probeReady = true;
</script></body></html>`;

const bytes = await readFile(file);
const json = JSON.parse(bytes.subarray(20, 20 + bytes.readUInt32LE(12)).toString("utf8"));
const decoder = (await readFile(path.join(here, "node_modules/three/examples/jsm/libs/meshopt_decoder.module.js"), "utf8"))
  .replace(/export\s*\{\s*MeshoptDecoder\s*\};?/, "window.MeshoptDecoder = MeshoptDecoder;");

const browser = await chromium.launch({ executablePath, args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"] });
const errors = [];
try {
  const page = await browser.newPage();
  page.on("console", (message) => { if (message.type() === "error") errors.push(`console: ${message.text()}`); });
  page.on("pageerror", (error) => errors.push(`page: ${error.message}`));
  await page.route(`${ORIGIN}/**`, async (route) => {
    const url = new URL(route.request().url());
    if (url.pathname === "/") return route.fulfill({ contentType: "text/html", body: PAGE });
    if (url.pathname === "/meshopt_decoder.js") return route.fulfill({ contentType: "text/javascript", body: decoder });
    if (await fromDisk(route, url.pathname, here)) return;
    return route.fulfill({ status: 404, body: "" });
  });
  await page.goto(`${ORIGIN}/`, { waitUntil: "load" });
  await page.waitForFunction(() => window.probeReady === true, null, { timeout: 60000 });
  const result = await page.evaluate((ts) => window.probe(ts), times.map(Number));
  process.stdout.write(JSON.stringify({ errors, extensions: json.extensionsUsed ?? [], ...result }));
} catch (error) {
  process.stdout.write(JSON.stringify({ errors: [...errors, `probe: ${error.message}`] }));
  process.exitCode = 1;
} finally {
  await browser.close();
}
