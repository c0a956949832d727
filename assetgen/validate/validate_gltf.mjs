// Validate a .glb/.gltf with the Khronos glTF validator; print its JSON report on stdout.
//
//   ASSETGEN_NODE_MODULES=DIR node validate_gltf.mjs FILE
//
// DIR is a node_modules folder holding gltf-validator (a checkout's tests/js/node_modules, or npm's global
// root after `npm install -g gltf-validator`): the script ships inside the Python package, away from both.
import { readFile } from "node:fs/promises";
import { createRequire } from "node:module";
import path from "node:path";

const require = createRequire(import.meta.url);
const validator = require(path.join(process.env.ASSETGEN_NODE_MODULES, "gltf-validator"));

const file = process.argv[2];
const bytes = new Uint8Array(await readFile(file));
const report = await validator.validateBytes(bytes, {
  uri: path.basename(file),
  maxIssues: 200,
  externalResourceFunction: async (uri) => new Uint8Array(await readFile(path.join(path.dirname(file), decodeURIComponent(uri)))),
});
process.stdout.write(JSON.stringify(report));
