// Load a .glb with three.js's GLTFLoader in headless Chromium (Debian's, through playwright-core), with its meshopt
// decoder set as a web page sets it up, so a compressed, textured avatar loads as a browser loads it (threejs_probe.mjs
// runs in node, which decodes no images).
//
//   node tests/js/threejs_browser_probe.mjs FILE.glb t1 t2 ... [--chromium PATH]
//
// The page is served by page.route: the page from memory, three from tests/js/node_modules through an import map and the
// file where it lies (disk_routes.mjs).
// The first clip plays once in an AnimationMixer, set to each time in turn. Prints JSON: {"errors": [page and console
// errors], "clips": [names], "meshes": {mesh name: {"names": [morph target names], "values": [[influences] per time]}},
// "materials": [names], "textures": [[width, height] of each material's map]}.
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
  process.stderr.write("usage: node threejs_browser_probe.mjs FILE.glb [t1 t2 ...] [--chromium PATH]\n");
  process.exit(2);
}
const here = path.dirname(fileURLToPath(import.meta.url));
const ORIGIN = "http://assetgen.test";
const FILE_URL = fsUrl(file); // where it lies: the buffers it references by URI resolve beside it

const PAGE = `<!doctype html><html><body>
<script type="importmap">{"imports": {"three": "/node_modules/three/build/three.module.js",
                                       "three/addons/": "/node_modules/three/examples/jsm/"}}</script>
<script type="module">
import { AnimationMixer, LoopOnce } from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { MeshoptDecoder } from "three/addons/libs/meshopt_decoder.module.js";
window.probe = async (times) => {
  const loader = new GLTFLoader().setMeshoptDecoder(MeshoptDecoder);
  const gltf = await loader.loadAsync("${ORIGIN}${FILE_URL}");
  const morphed = [];
  const materials = new Set();
  const textures = [];
  gltf.scene.traverse((object) => {
    if (object.isMesh) {
      if (!materials.has(object.material.name)) {
        materials.add(object.material.name);
        if (object.material.map) textures.push([object.material.map.image.width, object.material.map.image.height]);
      }
      if (object.morphTargetInfluences?.length) morphed.push(object);
    }
  });
  const meshes = {};
  for (const m of morphed) {
    const names = Object.entries(m.morphTargetDictionary).sort((a, b) => a[1] - b[1]).map(([name]) => name);
    meshes[m.name] = { names, values: [] };
  }
  if (gltf.animations.length) {
    const mixer = new AnimationMixer(gltf.scene);
    const action = mixer.clipAction(gltf.animations[0]);
    action.setLoop(LoopOnce, 1);
    action.clampWhenFinished = true;
    for (const t of times) {
      action.reset().play();
      mixer.setTime(t);
      for (const m of morphed) meshes[m.name].values.push(Array.from(m.morphTargetInfluences));
    }
  }
  return { clips: gltf.animations.map((c) => c.name), meshes, materials: [...materials], textures };
};
window.probeReady = true;
</script></body></html>`;

const browser = await chromium.launch({ executablePath, args: ["--no-sandbox"] });
const errors = [];
try {
  const page = await browser.newPage();
  page.on("console", (message) => { if (message.type() === "error") errors.push(`console: ${message.text()}`); });
  page.on("pageerror", (error) => errors.push(`page: ${error.message}`));
  await page.route(`${ORIGIN}/**`, async (route) => {
    const url = new URL(route.request().url());
    if (url.pathname === "/") return route.fulfill({ contentType: "text/html", body: PAGE });
    if (await fromDisk(route, url.pathname, here)) return;
    return route.fulfill({ status: 404, body: "" });
  });
  await page.goto(`${ORIGIN}/`, { waitUntil: "load" });
  await page.waitForFunction(() => window.probeReady === true, null, { timeout: 60000 });
  const result = await page.evaluate((ts) => window.probe(ts), times.map(Number));
  process.stdout.write(JSON.stringify({ errors, ...result }));
} catch (error) {
  process.stdout.write(JSON.stringify({ errors: [...errors, `probe: ${error.message}`] }));
  process.exitCode = 1;
} finally {
  await browser.close();
}
