// ngif viewer: joint sliders and presets → POST /animate → GLB shown with orbit controls;
// a motion file → POST /animate/sequence → an animated GLB played with play/pause and a frame slider.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";

const DEG = Math.PI / 180;
// [label, SMPL joint, axis-angle component (0 x, 1 y, 2 z), sign, min, max] — y up, the body faces +z.
const SLIDERS = [
  ["Body turn", 0, 1, 1, -180, 180],
  ["Spine bend", 3, 0, 1, -30, 60],
  ["Head turn", 12, 1, 1, -70, 70],
  ["L arm up", 16, 2, 1, -80, 150],
  ["R arm up", 17, 2, -1, -80, 150],
  ["L elbow bend", 18, 1, -1, 0, 140],
  ["R elbow bend", 19, 1, 1, 0, 140],
  ["L leg forward", 1, 0, -1, -40, 110],
  ["R leg forward", 2, 0, -1, -40, 110],
  ["L knee bend", 4, 0, 1, 0, 140],
  ["R knee bend", 5, 0, 1, 0, 140],
];
const PRESETS = {
  "T-pose": {},
  "A-pose": { "L arm up": -45, "R arm up": -45 },
  Walk: { "L arm up": -70, "R arm up": -70, "L elbow bend": 15, "R elbow bend": 15,
          "L leg forward": 25, "R leg forward": -15, "L knee bend": 10, "R knee bend": 25 },
  Wave: { "L arm up": -70, "R arm up": 100, "R elbow bend": 70, "Head turn": -20 },
  Sit: { "L arm up": -60, "R arm up": -60, "L elbow bend": 40, "R elbow bend": 40,
         "L leg forward": 90, "R leg forward": 90, "L knee bend": 90, "R knee bend": 90 },
};

const body = document.body;
const statusEl = document.getElementById("status");
const statsEl = document.getElementById("stats");
const values = Object.fromEntries(SLIDERS.map(([label]) => [label, 0]));
const inputs = {};

function recordError(message) {
  body.dataset.errors = String(Number(body.dataset.errors) + 1);
  statusEl.textContent = message;
  statusEl.className = "error";
}
window.addEventListener("error", (e) => recordError(`error: ${e.message}`));
window.addEventListener("unhandledrejection", (e) => recordError(`error: ${e.reason}`));

// --- controls -----------------------------------------------------------------------------
// A labelled range input with its value shown beside it, in the panel section `parent`; on input,
// `changed(value)` then a new mesh request.
function sliderRow(parent, label, min, max, step, changed) {
  const row = document.createElement("label");
  row.className = "slider";
  row.innerHTML = `<span>${label}</span><input type="range" min="${min}" max="${max}" step="${step}" value="0"><output>0</output>`;
  const input = row.querySelector("input");
  const output = row.querySelector("output");
  input.addEventListener("input", () => {
    changed(Number(input.value));
    output.textContent = input.value;
    request();
  });
  document.getElementById(parent).append(row);
  return { input, output };
}

for (const [label, , , , min, max] of SLIDERS) {
  inputs[label] = sliderRow("sliders", label, min, max, 1, (value) => { values[label] = value; });
}

function setValues(preset) {
  for (const [label] of SLIDERS) {
    values[label] = preset[label] ?? 0;
    inputs[label].input.value = values[label];
    inputs[label].output.textContent = values[label];
  }
}

for (const name of Object.keys(PRESETS)) {
  const button = document.createElement("button");
  button.type = "button";
  button.textContent = name;
  button.addEventListener("click", () => { stopMotion(); setValues(PRESETS[name]); request(); });
  document.getElementById("presets").append(button);
}
for (const id of ["resolution", "normals"]) document.getElementById(id).addEventListener("change", () => request());

function poseVector() {
  const pose = new Array(72).fill(0);
  for (const [label, joint, axis, sign] of SLIDERS) pose[joint * 3 + axis] += sign * values[label] * DEG;
  return pose;
}

// --- walk cycle: eight key poses, each fetched in turn ----------------------------------------
let motion = null;
const playButton = document.getElementById("play");
function walkFrame(k) {
  const t = (2 * Math.PI * k) / 8;
  return {
    "L arm up": -70, "R arm up": -70, "L elbow bend": 20, "R elbow bend": 20,
    "L leg forward": 28 * Math.sin(t), "R leg forward": -28 * Math.sin(t),
    "L knee bend": 35 * Math.max(0, Math.sin(t - 1)), "R knee bend": 35 * Math.max(0, -Math.sin(t - 1)),
  };
}
function stopMotion() { motion = null; playButton.classList.remove("active"); playButton.textContent = "▶ Walk cycle"; }
playButton.addEventListener("click", () => {
  if (motion) { stopMotion(); return; }
  motion = { frame: 0 };
  playButton.classList.add("active");
  playButton.textContent = "■ Stop";
  setValues(walkFrame(0));
  request();
});

// --- scene --------------------------------------------------------------------------------
const view = document.getElementById("view");
const renderer = new THREE.WebGLRenderer({ antialias: true });
renderer.setPixelRatio(window.devicePixelRatio);
view.append(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xe4e8ee);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8f99, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.8);
sun.position.set(1.5, 3, 2.5);
scene.add(sun);
const grid = new THREE.GridHelper(4, 20, 0x9aa3b0, 0xc4cad3);
scene.add(grid);
const camera = new THREE.PerspectiveCamera(35, 1, 0.01, 100);
camera.position.set(0.8, 1.3, 4.2);
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0, 0.9, 0);
controls.enableDamping = true;
const material = new THREE.MeshStandardMaterial({ color: 0xc7a98c, roughness: 0.65, metalness: 0.0 });
let current = null;
let fitted = false;

function resize() {
  const { clientWidth: w, clientHeight: h } = view;
  renderer.setSize(w, h, false);
  camera.aspect = w / Math.max(h, 1);
  camera.updateProjectionMatrix();
}
window.addEventListener("resize", resize);
resize();
renderer.setAnimationLoop(() => { controls.update(); renderer.render(scene, camera); });

function show(gltf) {
  gltf.scene.traverse((o) => { if (o.isMesh) o.material = material; });
  if (current) { scene.remove(current); current.traverse((o) => o.geometry?.dispose()); }
  current = gltf.scene;
  scene.add(current);
  const box = new THREE.Box3().setFromObject(current);
  grid.position.y = box.min.y;
  if (!fitted) {
    const center = box.getCenter(new THREE.Vector3());
    const size = box.getSize(new THREE.Vector3()).length();
    controls.target.copy(center);
    camera.position.copy(center).add(new THREE.Vector3(0.35, 0.2, 1).multiplyScalar(size * 1.7));
    fitted = true;
  }
}

// --- requests: one in flight; the latest settings win --------------------------------------
const loader = new GLTFLoader();
let inFlight = false;
let again = false;
let lastUrl = null;

function request() {
  stopSequence();
  if (inFlight) { again = true; return; }
  inFlight = true;
  again = false;
  animate().finally(() => {
    inFlight = false;
    if (motion && !again) { motion.frame = (motion.frame + 1) % 8; setValues(walkFrame(motion.frame)); again = true; }
    if (again) request();
  });
}

async function animate() {
  const payload = {
    pose: poseVector(),
    betas: betas ?? undefined, // none until a shape slider moves: the model's subject's
    resolution: Number(document.getElementById("resolution").value),
    normals: document.getElementById("normals").value,
  };
  statusEl.className = "";
  statusEl.textContent = "animating…";
  const started = performance.now();
  const response = await fetch("/animate", {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(payload),
  });
  if (!response.ok) {
    const problem = await response.json().catch(() => ({}));
    statusEl.className = "error";
    statusEl.textContent = `${response.status}: ${problem.error?.message ?? response.statusText}`;
    return;
  }
  const buffer = await response.arrayBuffer();
  const gltf = await loader.parseAsync(buffer, "");
  show(gltf);
  if (lastUrl) URL.revokeObjectURL(lastUrl);
  lastUrl = URL.createObjectURL(new Blob([buffer], { type: "model/gltf-binary" }));
  document.getElementById("download").href = lastUrl;
  const h = (name) => response.headers.get(name) ?? "?";
  const total = /total;dur=([\d.]+)/.exec(h("Server-Timing"))?.[1] ?? "?";
  statsEl.textContent = `${h("X-Ngif-Vertices")} vertices · ${h("X-Ngif-Faces")} faces\n`
    + `${h("X-Ngif-Queries")} network queries (dense: ${h("X-Ngif-Queries-Dense")})\n`
    + `server ${total} ms · round trip ${Math.round(performance.now() - started)} ms`;
  showReady(response);
  body.dataset.meshes = String(Number(body.dataset.meshes) + 1);
  body.dataset.state = "loaded";
}

// --- motions: one animated GLB, a mesh per frame switched on for its time step ------------
const motionFile = document.getElementById("motion-file");
const motionPlay = document.getElementById("motion-play");
const motionFrame = document.getElementById("motion-frame");
const motionLabel = document.getElementById("motion-label");
let sequence = null; // { mixer, action, frames, fps, playing, seen, timer, ticker }
const TICK_MS = 1000 / 60; // the playback clock: a timer, not the render loop (which headless browsers starve)

function stopSequence() {
  if (!sequence) return;
  clearInterval(sequence.ticker);
  sequence.mixer.stopAllAction();
  sequence = null;
  motionPlay.disabled = motionFrame.disabled = true;
  motionLabel.textContent = "–";
}

function shownFrame() {
  return current.children.findIndex((node) => node.scale.x > 0);
}

function tickSequence() {
  sequence.timer.update();
  if (sequence.playing) sequence.mixer.update(sequence.timer.getDelta());
  const frame = shownFrame();
  if (frame < 0) return;
  sequence.seen.add(frame);
  body.dataset.motionSeen = String(sequence.seen.size);
  body.dataset.motionFrame = String(frame);
  motionFrame.value = String(frame);
  motionLabel.textContent = `${frame + 1}/${sequence.frames}`;
}

function setPlaying(playing) {
  sequence.playing = playing;
  motionPlay.textContent = playing ? "❚❚" : "▶";
  body.dataset.motionState = playing ? "playing" : "paused";
}

motionPlay.addEventListener("click", () => sequence && setPlaying(!sequence.playing));
motionFrame.addEventListener("input", () => {
  if (!sequence) return;
  setPlaying(false);
  sequence.action.time = (Number(motionFrame.value) + 0.5) / sequence.fps; // mid-step: STEP keys
  sequence.mixer.update(0);
});

async function animateSequence(blob, name) {
  stopMotion();
  stopSequence();
  statusEl.className = "";
  statusEl.textContent = `animating ${name}…`;
  const json = name.endsWith(".json");
  const resolution = document.getElementById("resolution").value;
  const response = await fetch(`/animate/sequence?resolution=${resolution}`, {
    method: "POST", headers: { "Content-Type": json ? "application/json" : "application/octet-stream" }, body: blob,
  });
  if (!response.ok) {
    const problem = await response.json().catch(() => ({}));
    statusEl.className = "error";
    statusEl.textContent = `${response.status}: ${problem.error?.message ?? response.statusText}`;
    return;
  }
  const gltf = await loader.parseAsync(await response.arrayBuffer(), "");
  show(gltf);
  const mixer = new THREE.AnimationMixer(gltf.scene);
  const action = mixer.clipAction(gltf.animations[0]);
  action.play();
  const frames = Number(response.headers.get("X-Ngif-Frames"));
  const fps = Number(response.headers.get("X-Ngif-Fps"));
  sequence = { mixer, action, frames, fps, seen: new Set(), timer: new THREE.Timer() };
  sequence.ticker = setInterval(tickSequence, TICK_MS);
  motionFrame.max = String(frames - 1);
  motionPlay.disabled = motionFrame.disabled = false;
  setPlaying(true);
  body.dataset.motionFrames = String(frames);
  statsEl.textContent = `${name}: ${frames} frames at ${sequence.fps} fps`;
  showReady(response);
}

motionFile.addEventListener("change", () => {
  const file = motionFile.files[0];
  if (file) animateSequence(file, file.name);
});

// --- body shape: β1…β3 sliders from the model's subject's betas; the server flags untrained shapes ----
let defaultBetas = new Array(10).fill(0);
let betas = null; // the defaults with the sliders' values, once a slider moved
const shapeInputs = [0, 1, 2].map((i) => sliderRow("shape", `β${i + 1}`, -3, 3, 0.1, (value) => {
  betas ??= [...defaultBetas];
  betas[i] = value;
}));
const shapeLoaded = fetch("/v2/models/ngif").then((r) => (r.ok ? r.json() : null)).then((info) => {
  const given = info?.parameters?.metadata?.["ngif.default_betas"];
  if (Array.isArray(given) && given.length === 10) defaultBetas = given.map(Number);
  shapeInputs.forEach(({ input, output }, i) => {
    input.value = String(defaultBetas[i]);
    output.textContent = String(Number(defaultBetas[i].toFixed(2)));
  });
}, () => {});

function showReady(response) { // "ready", or which betas the model was never trained on
  const outside = response.headers.get("X-Ngif-Betas-Outside-Training");
  body.dataset.betasOutside = outside ?? "";
  statusEl.className = outside ? "warning" : "";
  statusEl.textContent = outside
    ? `ready · ${outside.split(",").map((i) => `β${Number(i) + 1}`).join(", ")} outside the body shapes this model was trained on`
    : "ready";
}

const params = new URLSearchParams(window.location.search);
shapeLoaded.then(() => shapeInputs.forEach(({ input }, i) => { // ?beta1=…: as if that slider moved
  if (!params.has(`beta${i + 1}`)) return;
  input.value = params.get(`beta${i + 1}`);
  input.dispatchEvent(new Event("input"));
}));
if (params.has("resolution")) document.getElementById("resolution").value = params.get("resolution");
setValues(PRESETS[params.get("preset") ?? "A-pose"] ?? {});
if (params.has("motion")) { // a motion's URL (tests: a data: URL), played as an uploaded file would be
  const url = params.get("motion");
  fetch(url).then((r) => r.blob()).then((blob) => animateSequence(blob, params.get("motion-name") ?? "motion.json"));
} else {
  request();
}
