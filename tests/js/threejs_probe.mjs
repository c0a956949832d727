// Load a .glb with three.js's GLTFLoader in node and report what a web viewer would play.
//
//   node tests/js/threejs_probe.mjs FILE.glb t1 t2 ...
//
// Prints JSON: {"morphTargetDictionary": {name: index}, "clips": [{"name", "duration"}],
// "influences": [[...] per requested time]} for the first mesh with morph targets, the influences
// sampled by an AnimationMixer playing the first clip once (held at its last key after the end), and
// "meshes": {mesh name: [[...] per requested time]} for every mesh with morph targets, and "nodes": {name:
// [[x, y, z, w] per requested time]}: the local rotation of every named node the first clip turns.
// GLBs without textures only: no DOM, no image decoding. Buffers by URI (a bake's shared heads/NAME.bin) are read
// from beside the file.
import { readFileSync } from "node:fs";
import { readFile } from "node:fs/promises";
import { dirname } from "node:path";
import { AnimationMixer, LoadingManager, LoopOnce } from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

const [file, ...times] = process.argv.slice(2);
if (!file) {
  process.stderr.write("usage: node threejs_probe.mjs FILE.glb [t1 t2 ...]\n");
  process.exit(2);
}
globalThis.self ??= globalThis; // GLTFLoader reads self.URL for image blobs only
globalThis.ProgressEvent ??= class extends Event { // FileLoader reports progress as the browser does
  constructor(type, init = {}) { super(type); Object.assign(this, init); }
};

const bytes = await readFile(file);
const data = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
const manager = new LoadingManager();
// node's fetch reads no file: URLs, but data: ones
manager.setURLModifier((url) => url.startsWith("data:") ? url : `data:application/octet-stream;base64,${readFileSync(decodeURIComponent(url)).toString("base64")}`);
const gltf = await new Promise((resolve, reject) => new GLTFLoader(manager).parse(data, `${dirname(file)}/`, resolve, reject));

let mesh = null;
const morphed = [];
gltf.scene.traverse((object) => {
  if (object.isMesh && object.morphTargetInfluences?.length) {
    if (mesh === null) mesh = object;
    morphed.push(object);
  }
});
if (mesh === null) {
  process.stderr.write(`${file}: no mesh with morph targets\n`);
  process.exit(1);
}

const clips = gltf.animations.map((clip) => ({ name: clip.name, duration: clip.duration }));
const influences = [];
const meshes = Object.fromEntries(morphed.map((m) => [m.name, []]));
const turned = new Set((gltf.animations[0]?.tracks ?? []).filter((t) => t.name.endsWith(".quaternion")).map((t) => t.name.slice(0, -11)));
const rotated = [];
gltf.scene.traverse((object) => { if (turned.has(object.name)) rotated.push(object); });
const nodes = Object.fromEntries(rotated.map((o) => [o.name, []]));
const record = () => {
  influences.push(Array.from(mesh.morphTargetInfluences));
  for (const m of morphed) meshes[m.name].push(Array.from(m.morphTargetInfluences));
  for (const o of rotated) nodes[o.name].push([o.quaternion.x, o.quaternion.y, o.quaternion.z, o.quaternion.w]);
};
if (gltf.animations.length) {
  const mixer = new AnimationMixer(gltf.scene);
  const action = mixer.clipAction(gltf.animations[0]);
  action.setLoop(LoopOnce, 1);
  action.clampWhenFinished = true;
  for (const t of times) {
    action.reset().play(); // a clamped LoopOnce action stays paused; each time starts afresh
    mixer.setTime(Number(t));
    record();
  }
} else {
  for (const _ of times) record();
}

process.stdout.write(JSON.stringify({ morphTargetDictionary: mesh.morphTargetDictionary, clips, influences, meshes, nodes }));
