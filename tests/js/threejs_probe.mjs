// Load a .glb with three.js's GLTFLoader in node and report what a web viewer would play.
//
//   node tests/js/threejs_probe.mjs FILE.glb t1 t2 ...
//
// Prints JSON: {"morphTargetDictionary": {name: index}, "clips": [{"name", "duration"}],
// "influences": [[...] per requested time]} for the first mesh with morph targets, the influences
// sampled by an AnimationMixer playing the first clip once (held at its last key after the end).
// Only self-contained GLBs without textures are supported: no DOM, no image decoding.
import { readFile } from "node:fs/promises";
import { AnimationMixer, LoopOnce } from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

const [file, ...times] = process.argv.slice(2);
if (!file) {
  process.stderr.write("usage: node threejs_probe.mjs FILE.glb [t1 t2 ...]\n");
  process.exit(2);
}
globalThis.self ??= globalThis; // GLTFLoader reads self.URL for image blobs only

const bytes = await readFile(file);
const data = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
const gltf = await new Promise((resolve, reject) => new GLTFLoader().parse(data, "", resolve, reject));

let mesh = null;
gltf.scene.traverse((object) => {
  if (mesh === null && object.isMesh && object.morphTargetInfluences?.length) mesh = object;
});
if (mesh === null) {
  process.stderr.write(`${file}: no mesh with morph targets\n`);
  process.exit(1);
}

const clips = gltf.animations.map((clip) => ({ name: clip.name, duration: clip.duration }));
const influences = [];
if (gltf.animations.length) {
  const mixer = new AnimationMixer(gltf.scene);
  const action = mixer.clipAction(gltf.animations[0]);
  action.setLoop(LoopOnce, 1);
  action.clampWhenFinished = true;
  for (const t of times) {
    action.reset().play(); // a clamped LoopOnce action stays paused; each time starts afresh
    mixer.setTime(Number(t));
    influences.push(Array.from(mesh.morphTargetInfluences));
  }
} else {
  for (const _ of times) influences.push(Array.from(mesh.morphTargetInfluences));
}

process.stdout.write(JSON.stringify({ morphTargetDictionary: mesh.morphTargetDictionary, clips, influences }));
