// The review page's player: the selected line's clip from its heads/NAME.glb, played by three.js with the line's
// audio as the clock (so sound and mouth agree), scrub, loop and frame stepping, and the clip's shape weights
// plotted beside it with a playhead. A module: it loads over HTTP (assetgen review BAKE_DIR --serve), not file://.
import {
  AnimationMixer, Box3, Color, DirectionalLight, HemisphereLight, LoaderUtils, LoopOnce, PerspectiveCamera, Scene, Vector3,
  WebGLRenderer,
} from "three";
import { GLTFLoader } from "./three/examples/jsm/loaders/GLTFLoader.js";
import { MeshoptDecoder } from "./three/examples/jsm/libs/meshopt_decoder.module.js";

const $ = (id) => document.getElementById(id);
const app = window.reviewApp;
const canvas = $("view");
const renderer = new WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(Math.min(2, window.devicePixelRatio || 1));
renderer.setSize(canvas.clientWidth, canvas.clientHeight, false);
const scene = new Scene();
scene.background = new Color(0x2a2e36);
scene.add(new HemisphereLight(0xffffff, 0x50555f, 1.6));
const key = new DirectionalLight(0xffffff, 2.2);
key.position.set(0.6, 1.0, 1.4);
scene.add(key);
const rim = new DirectionalLight(0xbfd4ff, 0.8);
rim.position.set(-1.2, 0.4, -0.8);
scene.add(rim);
const camera = new PerspectiveCamera(30, 1, 0.001, 100);
const loader = new GLTFLoader().setMeshoptDecoder(MeshoptDecoder);
const files = new Map();  // clip file URL → Promise of its glTF, loaded once for all its lines
const documents = new Map();  // a shared clip file's URL → Promise of its JSON
let lineClip = { key: null, promise: null };  // the last line loaded alone from a shared clip file
const alone = new WeakSet();  // the glTFs of lines loaded alone: disposed when the next line replaces them
const audio = new Audio();
audio.preload = "auto";

const player = {
  line: null, gltf: null, file: null, mixer: null, action: null, face: null, track: null, duration: 0, fps: 60,
  time: 0, playing: false, wallStart: 0, usesAudio: false, view: { yaw: 0, pitch: 0.08, distance: 1, center: new Vector3() },
  curves: null, loading: null,
};

function message(text) {
  $("player-message").hidden = !text;
  $("player-message").textContent = text || "";
}

function loadFile(url) {
  if (!files.has(url)) files.set(url, loader.loadAsync(url));
  return files.get(url);
}

async function glbJson(url) {  // the JSON chunk of a GLB (a shared clip file has no other)
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${response.status} ${response.statusText}`);
  const bytes = await response.arrayBuffer();
  const length = new DataView(bytes).getUint32(12, true);
  return JSON.parse(new TextDecoder().decode(new Uint8Array(bytes, 20, length)));
}

async function parseLine(url, id) {  // the head and this one clip: three.js fetches only the buffers they read
  if (!documents.has(url)) documents.set(url, glbJson(url));
  const document = await documents.get(url);
  const own = (document.animations || []).filter((a) => a.name === id);
  const gltf = await loader.parseAsync(JSON.stringify({ ...document, animations: own }), LoaderUtils.extractUrlBase(url));
  alone.add(gltf);
  return gltf;
}

function loadClip(line) {
  // a shared bake's clip file reads each clip's keys from its line's GLB: loaded whole, it would fetch all its lines'
  if (!line.clip_shared) return loadFile(line.clip);
  const key = `${line.clip}#${line.id}`;
  if (lineClip.key !== key) lineClip = { key, promise: parseLine(line.clip, line.id) };
  return lineClip.promise;
}

function dispose(gltf) {  // a line's own copy of the head, replaced by the next line's: its GPU buffers freed
  gltf.scene.traverse((object) => {
    if (object.geometry) object.geometry.dispose();
    for (const material of [].concat(object.material || [])) {
      for (const value of Object.values(material)) if (value && value.isTexture) value.dispose();
      material.dispose();
    }
  });
}

function faceOf(root, meshName) {  // the mesh the line was solved on, else the first with morph targets
  let first = null, named = null;
  root.traverse((object) => {
    if (object.isMesh && object.morphTargetInfluences && object.morphTargetInfluences.length) {
      first = first || object;
      if (meshName && (object.name === meshName || object.geometry.name === meshName)) named = named || object;
    }
  });
  return named || first;
}

async function show(line) {
  pause();
  player.line = line;
  player.fps = line.fps || 60;
  message("");
  if (!line.clip) {
    unload();
    message(line.status === "baked" ? "This line has no glTF file to play (bake it with glb or gltf among its formats)." : `This line failed: ${line.error || ""}`);
    return drawCurves();
  }
  const loading = (player.loading = loadClip(line));
  let gltf;
  try {
    if (!player.gltf) message(`loading ${decodeURI(line.clip.replace(/^\.\.\//, ""))}…`);
    gltf = await loading;
    message("");
  } catch (error) {
    unload();
    message(`${decodeURI(line.clip)} could not be loaded: ${error.message || error}`);
    return drawCurves();
  }
  if (player.loading !== loading || player.line !== line) return;  // another line was picked meanwhile
  // a clip file names each clip by its line; a line's own glTF (a bake of .gltf lines) may hold just one
  const clip = gltf.animations.find((a) => a.name === line.id) || (gltf.animations.length === 1 ? gltf.animations[0] : null);
  if (!clip) {
    unload();
    message(`${decodeURI(line.clip)} holds no clip named ${line.id}; re-bake the script`);
    return drawCurves();
  }
  if (player.gltf !== gltf) {
    const previous = player.gltf;
    if (previous) scene.remove(previous.scene);
    scene.add(gltf.scene);
    player.gltf = gltf;
    player.face = faceOf(gltf.scene, line.mesh);
    if (player.file !== line.clip) frame(player.face || gltf.scene);  // the next line of the same file keeps the view
    player.file = line.clip;
    player.mixer = new AnimationMixer(gltf.scene);
    if (previous && alone.has(previous)) dispose(previous);
  }
  player.face = faceOf(gltf.scene, line.mesh);
  player.mixer.stopAllAction();
  player.action = player.mixer.clipAction(clip);
  player.action.setLoop(LoopOnce, 1);
  player.action.clampWhenFinished = true;
  player.duration = clip.duration;
  const faceName = player.face ? player.face.name : "";
  const tracks = clip.tracks.filter((t) => t.name.endsWith(".morphTargetInfluences"));
  player.track = tracks.find((t) => t.name === `${faceName}.morphTargetInfluences`) || tracks[0] || null;
  player.usesAudio = !!line.audio;
  if (line.audio) {
    audio.src = line.audio;
    audio.load();
  } else {
    audio.removeAttribute("src");
    audio.load();
  }
  $("scrub").max = String(player.duration);
  player.curves = sampleCurves();
  apply(0);
}

function unload() {
  if (player.gltf) scene.remove(player.gltf.scene);
  if (player.gltf && alone.has(player.gltf)) {
    dispose(player.gltf);
    lineClip = { key: null, promise: null };
  }
  Object.assign(player, { gltf: null, file: null, mixer: null, action: null, face: null, track: null, duration: 0, curves: null, time: 0 });
  audio.removeAttribute("src");
  updateClock();
}

function frame(object) {  // look at the face from the front, a little above
  object.updateWorldMatrix(true, true);
  const box = new Box3().setFromObject(object);
  const size = box.getSize(new Vector3()).length() || 1;
  box.getCenter(player.view.center);
  player.view.distance = size * 1.55;
  player.view.yaw = 0;
  player.view.pitch = 0.08;
  placeCamera();
}

function placeCamera() {
  const { yaw, pitch, distance, center } = player.view;
  camera.position.set(center.x + distance * Math.sin(yaw) * Math.cos(pitch), center.y + distance * Math.sin(pitch),
    center.z + distance * Math.cos(yaw) * Math.cos(pitch));
  camera.near = distance / 100;
  camera.far = distance * 100;
  camera.aspect = canvas.clientWidth / canvas.clientHeight;
  camera.updateProjectionMatrix();
  camera.lookAt(center);
}

// -- the clock: the audio's when the line has audio, else the wall's ---------------------------------------------
function now() {
  if (!player.playing) return player.time;
  if (player.usesAudio) return audio.currentTime + (player.line.audio_start || 0);
  return (performance.now() - player.wallStart) / 1000;
}

function apply(t) {  // pose the head at clip time t, exactly as a three.js player of the file does
  player.time = Math.min(Math.max(0, t), player.duration);
  player.appliedAt = performance.now();
  if (player.action) {
    player.action.reset().play();  // a clamped LoopOnce action stays paused at its end; each time starts afresh
    player.mixer.setTime(player.time);
  }
  updateClock();
}

function updateClock() {
  const f = Math.round(player.time * player.fps), frames = Math.round(player.duration * player.fps);
  $("clock").textContent = player.duration ? `${player.time.toFixed(3)} / ${player.duration.toFixed(3)} s · frame ${f} / ${frames}` : "–";
  if (document.activeElement !== $("scrub")) $("scrub").value = String(player.time);
  $("play").textContent = player.playing ? "❚❚" : "▶";
}

async function play() {
  if (!player.action || player.playing) return;
  if (player.time >= player.duration - 1e-6) seek(0);
  player.playing = true;
  player.wallStart = performance.now() - player.time * 1000;
  if (player.usesAudio) {
    audio.loop = false;
    try {
      await audio.play();
    } catch (error) {
      player.usesAudio = false;  // play on the wall clock, and say why there is no sound
      player.wallStart = performance.now() - player.time * 1000;
      message("");
      $("clock").title = `audio could not play (${error.message}); the animation plays without it`;
    }
  }
  updateClock();
}

function pause() {
  if (!player.playing) return;
  player.time = Math.min(now(), player.duration);
  player.playing = false;
  audio.pause();
  apply(player.time);
}

function seek(t) {
  t = Math.min(Math.max(0, t), player.duration);
  if (player.line && player.line.audio) audio.currentTime = Math.max(0, t - (player.line.audio_start || 0));
  player.wallStart = performance.now() - t * 1000;
  apply(t);
}

function step(frames) {
  pause();
  seek((Math.round(player.time * player.fps) + frames) / player.fps);
}

function tick() {
  if (player.playing) {
    let t = now();
    if (t >= player.duration || (player.usesAudio && audio.ended)) {
      if ($("loop").checked) {
        seek(0);
        if (player.usesAudio) audio.play().catch(() => {});
        t = 0;
      } else {
        player.playing = false;
        audio.pause();
        t = player.duration;
      }
    }
    apply(t);
  }
  renderer.render(scene, camera);
  drawPlayhead();
  requestAnimationFrame(tick);
}

// -- the curves plot: every moving shape weight of the clip, sampled from the file's own interpolant ------------
const plot = $("curves");
const plotContext = plot.getContext("2d");
const base = document.createElement("canvas");
const PAD = { left: 34, right: 10, top: 34, bottom: 30 };

function sampleCurves() {
  if (!player.track || !player.face) return null;
  const names = Object.entries(player.face.morphTargetDictionary || {}).sort((a, b) => a[1] - b[1]).map((e) => e[0]);
  const interpolant = player.track.createInterpolant();
  const count = Math.max(2, Math.min(1500, Math.ceil(player.duration * player.fps * 2) + 1));
  const times = new Float64Array(count), values = names.map(() => new Float32Array(count));
  for (let i = 0; i < count; i++) {
    times[i] = (player.duration * i) / (count - 1);
    const result = interpolant.evaluate(times[i]);
    for (let k = 0; k < names.length; k++) values[k][i] = result[k];
  }
  const moving = names.map((name, k) => ({ name, values: values[k], peak: Math.max(...values[k].map(Math.abs)) }))
    .filter((c) => c.peak > 0.02);
  return { times, channels: moving };
}

function drawCurves() {
  const width = plot.clientWidth * (window.devicePixelRatio || 1), height = plot.clientHeight * (window.devicePixelRatio || 1);
  for (const c of [plot, base]) { c.width = width; c.height = height; }
  const g = base.getContext("2d");
  const scale = window.devicePixelRatio || 1;
  g.setTransform(scale, 0, 0, scale, 0, 0);
  const w = plot.clientWidth, h = plot.clientHeight;
  g.clearRect(0, 0, w, h);
  g.font = "11px system-ui, sans-serif";
  const line = player.line, curves = player.curves;
  if (!line || !curves || !player.duration) {
    g.fillStyle = "#9aa0ab";
    g.fillText(line && line.clip ? "no shape weights in this clip" : "no clip to plot", PAD.left, h / 2);
    return drawPlayhead();
  }
  const x = (t) => PAD.left + (t / player.duration) * (w - PAD.left - PAD.right);
  const y = (v) => h - PAD.bottom - v * (h - PAD.top - PAD.bottom);
  for (const s of line.sentences) {  // the alignment's sentences, on the audio's clock
    g.fillStyle = s.low_confidence ? "rgba(255,107,107,.12)" : "rgba(90,169,255,.07)";
    g.fillRect(x(s.start + line.audio_start), PAD.top, x(s.end + line.audio_start) - x(s.start + line.audio_start), h - PAD.top - PAD.bottom);
  }
  g.strokeStyle = "#2d313a";
  g.fillStyle = "#9aa0ab";
  g.lineWidth = 1;
  for (const v of [0, 0.5, 1]) {
    g.beginPath(); g.moveTo(PAD.left, y(v)); g.lineTo(w - PAD.right, y(v)); g.stroke();
    g.fillText(v.toFixed(1), 6, y(v) + 4);
  }
  const stepS = player.duration > 6 ? 1 : 0.5;
  for (let t = 0; t <= player.duration + 1e-9; t += stepS) g.fillText(`${t.toFixed(1)}`, x(t) - 6, h - 4);
  for (const [ipa, , start, end] of line.phones) {  // the phones, on the animation's clock
    g.strokeStyle = "#3a3f4a";
    g.beginPath(); g.moveTo(x(start), y(0)); g.lineTo(x(start), y(0) + 6); g.stroke();
    if (x(end) - x(start) > 9) g.fillText(ipa, (x(start) + x(end)) / 2 - 3, h - PAD.bottom + 15);
  }
  let legendX = PAD.left;
  curves.channels.forEach((channel, k) => {
    const colour = `hsl(${(k * 137.5) % 360}, 70%, 62%)`;
    g.strokeStyle = colour;
    g.lineWidth = 1.5;
    g.beginPath();
    channel.values.forEach((v, i) => (i ? g.lineTo(x(curves.times[i]), y(v)) : g.moveTo(x(curves.times[i]), y(v))));
    g.stroke();
    const label = channel.name.replace(/^mouth_/, "");
    const width = g.measureText(label).width + 12;
    if (legendX + width > w - PAD.right) return;
    g.fillStyle = colour;
    g.fillRect(legendX, 10, 8, 8);
    g.fillText(label, legendX + 10, 18);
    legendX += width + 4;
  });
  drawPlayhead();
}

function drawPlayhead() {
  if (!base.width) return;
  plotContext.setTransform(1, 0, 0, 1, 0, 0);
  plotContext.clearRect(0, 0, plot.width, plot.height);
  plotContext.drawImage(base, 0, 0);
  if (!player.duration) return;
  const scale = window.devicePixelRatio || 1;
  const px = (PAD.left + (player.time / player.duration) * (plot.clientWidth - PAD.left - PAD.right)) * scale;
  plotContext.strokeStyle = "#ff5252";
  plotContext.fillStyle = "#ff5252";
  plotContext.lineWidth = 2 * scale;
  plotContext.beginPath(); plotContext.moveTo(px, PAD.top * scale); plotContext.lineTo(px, plot.height - PAD.bottom * scale); plotContext.stroke();
  plotContext.beginPath();  // a marker above the plot, where the curves are thickest
  plotContext.moveTo(px - 5 * scale, (PAD.top - 8) * scale); plotContext.lineTo(px + 5 * scale, (PAD.top - 8) * scale);
  plotContext.lineTo(px, PAD.top * scale); plotContext.fill();
}

function seekFromPlot(event) {
  if (!player.duration) return;
  const rect = plot.getBoundingClientRect();
  const t = ((event.clientX - rect.left - PAD.left) / (rect.width - PAD.left - PAD.right)) * player.duration;
  pause();
  seek(t);
}

// -- wiring --------------------------------------------------------------------------------------------------------
$("play").addEventListener("click", () => (player.playing ? pause() : play()));
$("prev-frame").addEventListener("click", () => step(-1));
$("next-frame").addEventListener("click", () => step(1));
$("scrub").addEventListener("input", () => { pause(); seek(Number($("scrub").value)); });
plot.addEventListener("pointerdown", (event) => { seekFromPlot(event); plot.setPointerCapture(event.pointerId); });
plot.addEventListener("pointermove", (event) => { if (event.buttons) seekFromPlot(event); });
let drag = null;
canvas.addEventListener("pointerdown", (event) => { drag = { x: event.clientX, y: event.clientY }; canvas.setPointerCapture(event.pointerId); });
canvas.addEventListener("pointerup", () => { drag = null; });
canvas.addEventListener("pointermove", (event) => {
  if (!drag) return;
  player.view.yaw -= (event.clientX - drag.x) * 0.01;
  player.view.pitch = Math.max(-1.2, Math.min(1.2, player.view.pitch + (event.clientY - drag.y) * 0.01));
  drag = { x: event.clientX, y: event.clientY };
  placeCamera();
});
canvas.addEventListener("wheel", (event) => {
  event.preventDefault();
  player.view.distance *= Math.exp(event.deltaY * 0.001);
  placeCamera();
}, { passive: false });
canvas.addEventListener("dblclick", () => player.face && frame(player.face));
document.addEventListener("keydown", (event) => {
  if (event.target.closest("input, textarea, select, button") || event.ctrlKey || event.metaKey || event.altKey) return;
  const keys = { " ": () => (player.playing ? pause() : play()), ArrowLeft: () => step(-1), ArrowRight: () => step(1),
                 l: () => { $("loop").checked = !$("loop").checked; } };
  if (keys[event.key]) { event.preventDefault(); keys[event.key](); }
});
window.addEventListener("review:select", (event) => show(event.detail).then(drawCurves));
window.addEventListener("review:seek", (event) => { pause(); seek(event.detail); play(); });
window.addEventListener("resize", drawCurves);

// what a test (or a curious reviewer in the console) can ask the player
window.reviewPlayer = {
  /** The player's state read in the next animation frame, after the player posed the head for it: ``time`` (the
   * clip time it posed, at ``posedAt`` on the page's clock) and ``audioTime`` (the audio's clock now, at ``wall``). */
  sample: () => new Promise((resolve) => requestAnimationFrame(() => resolve({
    wall: performance.now() / 1000, posedAt: player.appliedAt / 1000, line: player.line && player.line.id, playing: player.playing, time: player.time, duration: player.duration, fps: player.fps,
    audioTime: player.line && player.line.audio ? audio.currentTime + (player.line.audio_start || 0) : null,
    audioPaused: audio.paused, usesAudio: player.usesAudio,
    mesh: player.face ? player.face.name : null,
    names: player.face ? player.face.morphTargetDictionary : null,
    influences: player.face ? Array.from(player.face.morphTargetInfluences) : null,
  }))),
  /** Pixels of the 3D view unlike its background, as a fraction (0: blank). */
  coverage: () => {
    renderer.render(scene, camera);
    const gl = renderer.getContext();
    const width = gl.drawingBufferWidth, height = gl.drawingBufferHeight;
    const pixels = new Uint8Array(width * height * 4);
    gl.readPixels(0, 0, width, height, gl.RGBA, gl.UNSIGNED_BYTE, pixels);
    const [r0, g0, b0] = [0x2a, 0x2e, 0x36];  // scene.background, as sRGB bytes
    let differing = 0;
    for (let i = 0; i < pixels.length; i += 4) {
      if (Math.abs(pixels[i] - r0) + Math.abs(pixels[i + 1] - g0) + Math.abs(pixels[i + 2] - b0) > 24) differing++;
    }
    return differing / (width * height);
  },
  ready: () => !!player.action,
  play, pause, seek, step,
};

if (app) {
  const selected = app.selected();
  if (selected) show(selected).then(drawCurves);
} else {
  message("The page's data did not load.");
}
drawCurves();
requestAnimationFrame(tick);
