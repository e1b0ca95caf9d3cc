// The snippet viewer's page code (inlined by snippet/viewer.py; three.js comes from the page's import map).
// Data positions are in the project's z-up frame (x, y, z); three.js is y-up, so a point goes to (x, z, -y)
// and a yaw about +z becomes a turn about +Y, as in the glTF export.
import * as THREE from "three";

const DATA = JSON.parse(document.getElementById("snippet-data").textContent);
const TIMES = DATA.times;
const KEY_TIMES = DATA.keyframeTimes;
const HOLD_ENDS = DATA.holdEnds; // keyframe k is shown still from KEY_TIMES[k] to HOLD_ENDS[k]
const DURATION = TIMES[TIMES.length - 1];
const EPS = 1e-6;
const SVG_NS = "http://www.w3.org/2000/svg";
const CHARACTER_NODE = "#2a5bd7";
const OBJECT_NODE = "#d62728";

const $ = (id) => document.getElementById(id);
const byId = new Map(DATA.instances.map((inst) => [inst.id, inst]));

// -- sampling: linear between animation samples, the shorter way round for angles, visibility held ---------

function bracket(t) {
  if (t <= TIMES[0]) return [0, 0, 0];
  const last = TIMES.length - 1;
  if (t >= TIMES[last]) return [last, last, 0];
  let lo = 0;
  let hi = last;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (TIMES[mid] <= t) lo = mid;
    else hi = mid;
  }
  return [lo, hi, (t - TIMES[lo]) / (TIMES[hi] - TIMES[lo])];
}

function lerpAngle(a, b, f) {
  const d = Math.atan2(Math.sin(b - a), Math.cos(b - a));
  return a + d * f;
}

function sample(inst, t) {
  const [i, j, f] = bracket(t);
  const p = inst.positions;
  const position = [0, 1, 2].map((c) => p[3 * i + c] * (1 - f) + p[3 * j + c] * f);
  return {
    position,
    yaw: lerpAngle(inst.yaw[i], inst.yaw[j], f),
    head: lerpAngle(inst.head[i], inst.head[j], f),
    visible: inst.visible[f < 1 - EPS ? i : j] === 1,
    label: DATA.labelNames[inst.labels[f < 1 - EPS ? i : j]],
  };
}

function keyframeAt(t) {
  let k = 0;
  for (let i = 0; i < KEY_TIMES.length; i++) if (KEY_TIMES[i] <= t + EPS) k = i;
  return k;
}

// -- the 3D scene -----------------------------------------------------------------------------------------------

const view = $("view");
let renderer = null;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
} catch (problem) {
  const message = document.createElement("div");
  message.id = "message";
  message.textContent = "This browser cannot show WebGL, so the 3D view is off; the timeline and graph still work.";
  view.appendChild(message);
  console.warn(`snippet viewer: no WebGL: ${problem}`);
}
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xdfe3e8);
const camera = new THREE.PerspectiveCamera(45, 1, 0.05, 200);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8070, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(3, 8, 5);
scene.add(sun);

function colour(rgb) {
  return new THREE.Color().setRGB(rgb[0], rgb[1], rgb[2]);
}

function geometry(part) {
  const g = new THREE.BufferGeometry();
  g.setAttribute("position", new THREE.Float32BufferAttribute(part.positions, 3));
  g.setAttribute("normal", new THREE.Float32BufferAttribute(part.normals, 3));
  g.setIndex(part.indices);
  return g;
}

function material(rgb) {
  return new THREE.MeshStandardMaterial({ color: colour(rgb), roughness: 0.85, metalness: 0 });
}

const [roomX, roomY] = DATA.room;
const floor = new THREE.Mesh(new THREE.PlaneGeometry(roomX, roomY), material(DATA.floorColour));
floor.rotation.x = -Math.PI / 2; // the plane lies in x-y: turn it onto the y-up floor
scene.add(floor);
const wallMeshes = [];
for (const flat of DATA.walls || []) { // each wall piece's footprint, z-up (x, y pairs), cut away at wallHeight
  const shape = new THREE.Shape();
  for (let i = 0; i < flat.length; i += 2) (i ? shape.lineTo : shape.moveTo).call(shape, flat[i], flat[i + 1]);
  const wall = new THREE.Mesh(new THREE.ExtrudeGeometry(shape, { depth: DATA.wallHeight, bevelEnabled: false }),
    material(DATA.wallColour));
  wall.rotation.x = -Math.PI / 2; // the shape lies in x-y and extrudes along +z: stand it on the y-up floor
  wall.name = "wall";
  scene.add(wall);
  wallMeshes.push(wall);
}
const gridPoints = []; // half-metre lines over the room's floor only
for (let x = -roomX / 2; x <= roomX / 2 + EPS; x += 0.5) gridPoints.push(x, 0.003, -roomY / 2, x, 0.003, roomY / 2);
for (let y = -roomY / 2; y <= roomY / 2 + EPS; y += 0.5) gridPoints.push(-roomX / 2, 0.003, y, roomX / 2, 0.003, y);
const gridGeometry = new THREE.BufferGeometry();
gridGeometry.setAttribute("position", new THREE.Float32BufferAttribute(gridPoints, 3));
scene.add(new THREE.LineSegments(gridGeometry, new THREE.LineBasicMaterial({ color: 0x8c8c88 })));

const built = new Map(); // an object category -> {body, bodyMaterial}
function categoryParts(name) {
  if (!built.has(name)) {
    const c = DATA.categories[name];
    built.set(name, { body: geometry(c.body), bodyMaterial: material(c.colour) });
  }
  return built.get(name);
}

// -- the articulated figures: a three.js SkinnedMesh per character on its own skeleton --------------------------
// DATA.categories[c] has the rig (bones, parents, rest offsets, y-up) and the skinned body; each instance has the
// hips' world position (root) and every bone's local rotation (rotations, quaternions x, y, z, w) per sample,
// slerped between samples. The rest pose is a T-pose with every bone's axes aligned with the world's.

const skinGeometries = new Map();
function skinGeometry(name) {
  if (!skinGeometries.has(name)) {
    const skin = DATA.categories[name].skin;
    const g = geometry(skin);
    g.setAttribute("skinIndex", new THREE.Uint16BufferAttribute(skin.joints, 4));
    g.setAttribute("skinWeight", new THREE.Float32BufferAttribute(skin.weights, 4));
    skinGeometries.set(name, g);
  }
  return skinGeometries.get(name);
}

function buildFigure(inst) {
  const c = DATA.categories[inst.category];
  const bones = c.bones.map((name) => {
    const bone = new THREE.Bone();
    bone.name = name;
    return bone;
  });
  c.parents.forEach((p, j) => {
    bones[j].position.fromArray(c.offsets, 3 * j);
    if (p >= 0) bones[p].add(bones[j]);
  });
  const mesh = new THREE.SkinnedMesh(skinGeometry(inst.category), material(c.colour));
  mesh.name = `${inst.id} body`;
  mesh.add(bones[0]);
  mesh.bind(new THREE.Skeleton(bones)); // the bones at rest now: their inverses are the rest pose's
  mesh.frustumCulled = false; // the rest pose's bounds say nothing of where the figure walks to
  return { mesh, bones, quat: new Float32Array(4) };
}

function poseFigure(inst, figure, t) {
  const [i, j, f] = bracket(t);
  const J = figure.bones.length;
  const root = inst.root;
  figure.bones[0].position.set(...[0, 1, 2].map((c) => root[3 * i + c] * (1 - f) + root[3 * j + c] * f));
  for (let b = 0; b < J; b++) {
    THREE.Quaternion.slerpFlat(figure.quat, 0, inst.rotations, 4 * (i * J + b), inst.rotations, 4 * (j * J + b), f);
    figure.bones[b].quaternion.fromArray(figure.quat);
  }
}

const objects = new Map(); // id -> {group, height, figure (a character's skeleton and skinned body)}
for (const inst of DATA.instances) {
  const c = DATA.categories[inst.category];
  const group = new THREE.Group();
  group.name = inst.id;
  let figure = null;
  if (inst.rotations) { // a character: the group stays at the origin, the skeleton carries the figure
    figure = buildFigure(inst);
    group.add(figure.mesh);
  } else {
    const parts = categoryParts(inst.category);
    group.add(new THREE.Mesh(parts.body, parts.bodyMaterial));
  }
  scene.add(group);
  objects.set(inst.id, { group, height: c.height, figure });
}

// -- camera: orbit around a target (drag), pan (shift-drag or right-drag), zoom (wheel) -------------------------

// frame what happens: the box around every visible sample, not the whole room
const extent = { x0: Infinity, x1: -Infinity, y0: Infinity, y1: -Infinity };
for (const inst of DATA.instances) {
  for (let i = 0; i < TIMES.length; i++) {
    if (!inst.visible[i]) continue;
    extent.x0 = Math.min(extent.x0, inst.positions[3 * i]);
    extent.x1 = Math.max(extent.x1, inst.positions[3 * i]);
    extent.y0 = Math.min(extent.y0, inst.positions[3 * i + 1]);
    extent.y1 = Math.max(extent.y1, inst.positions[3 * i + 1]);
  }
}
if (!Number.isFinite(extent.x0)) Object.assign(extent, { x0: -roomX / 2, x1: roomX / 2, y0: -roomY / 2, y1: roomY / 2 });
const orbit = {
  target: new THREE.Vector3((extent.x0 + extent.x1) / 2, 0.6, -(extent.y0 + extent.y1) / 2),
  radius: 2.2 + 1.0 * Math.hypot(extent.x1 - extent.x0, extent.y1 - extent.y0),
  azimuth: 0.5,
  elevation: 0.75,
};

function placeCamera() {
  const { target, radius, azimuth, elevation } = orbit;
  camera.position.set(
    target.x + radius * Math.cos(elevation) * Math.sin(azimuth),
    target.y + radius * Math.sin(elevation),
    target.z + radius * Math.cos(elevation) * Math.cos(azimuth),
  );
  camera.lookAt(target);
}

if (renderer) {
  view.insertBefore(renderer.domElement, view.firstChild);
  const canvas = renderer.domElement;
  let drag = null;
  canvas.addEventListener("contextmenu", (event) => event.preventDefault());
  canvas.addEventListener("pointerdown", (event) => {
    drag = { x: event.clientX, y: event.clientY, pan: event.shiftKey || event.button === 2 };
    canvas.setPointerCapture(event.pointerId);
  });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (event) => {
    if (!drag) return;
    const dx = event.clientX - drag.x;
    const dy = event.clientY - drag.y;
    drag.x = event.clientX;
    drag.y = event.clientY;
    if (drag.pan) {
      const right = new THREE.Vector3().setFromMatrixColumn(camera.matrix, 0);
      const forward = new THREE.Vector3(Math.sin(orbit.azimuth), 0, Math.cos(orbit.azimuth));
      const scale = orbit.radius / 600;
      orbit.target.addScaledVector(right, -dx * scale).addScaledVector(forward, -dy * scale);
    } else {
      orbit.azimuth -= dx * 0.008;
      orbit.elevation = Math.min(1.55, Math.max(0.05, orbit.elevation + dy * 0.008));
    }
    draw();
  });
  canvas.addEventListener("wheel", (event) => {
    event.preventDefault();
    orbit.radius = Math.min(60, Math.max(0.8, orbit.radius * Math.exp(event.deltaY * 0.001)));
    draw();
  }, { passive: false });
  new ResizeObserver(() => resize()).observe(view);
}

function resize() {
  const width = Math.max(view.clientWidth, 1);
  const height = Math.max(view.clientHeight, 1);
  camera.aspect = width / height;
  camera.updateProjectionMatrix();
  if (renderer) {
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    renderer.setSize(width, height, false);
  }
  draw();
}

// -- labels over the 3D view ------------------------------------------------------------------------------------

const tags = new Map();
for (const inst of DATA.instances) {
  const tag = document.createElement("div");
  tag.className = "tag";
  const name = document.createElement("b");
  name.textContent = inst.id;
  const state = document.createElement("i");
  tag.append(name, " ", state);
  $("labels").appendChild(tag);
  tags.set(inst.id, { tag, state });
}

function headBone(figure) {
  if (figure.head === undefined) figure.head = Math.max(0, figure.bones.findIndex((b) => b.name === "head"));
  return figure.head;
}

function placeTags(states) {
  const show = $("show-tags").checked;
  const width = view.clientWidth;
  const height = view.clientHeight;
  const point = new THREE.Vector3();
  for (const inst of DATA.instances) {
    const { tag, state } = tags.get(inst.id);
    const s = states.get(inst.id);
    const [x, y, z] = s.position;
    const { figure } = objects.get(inst.id);
    if (figure) { // over the figure's head as it is posed: standing, seated or lying
      figure.bones[headBone(figure)].getWorldPosition(point);
      point.y += 0.3;
      point.project(camera);
    } else {
      point.set(x, z + objects.get(inst.id).height + 0.12, -y).project(camera);
    }
    const onScreen = point.z < 1 && Math.abs(point.x) <= 1.05 && Math.abs(point.y) <= 1.05;
    const tagged = DATA.categories[inst.category].kind !== "furniture"; // furniture has no label worth a tag
    tag.style.display = show && tagged && s.visible && onScreen && renderer ? "" : "none";
    tag.style.left = `${((point.x + 1) / 2) * width}px`;
    tag.style.top = `${((1 - point.y) / 2) * height}px`;
    state.textContent = s.label || "";
  }
}

// -- the keyframe graph (SVG) -----------------------------------------------------------------------------------

const svg = $("graph");
const layout = new Map(); // every instance keeps one place on a circle, so nodes stay put between keyframes
DATA.instances.forEach((inst, i) => {
  const angle = -Math.PI / 2 + (2 * Math.PI * i) / DATA.instances.length;
  layout.set(inst.id, [180 + 125 * Math.cos(angle), 172 + 125 * Math.sin(angle)]);
});

function svgElement(name, attributes, parent) {
  const element = document.createElementNS(SVG_NS, name);
  for (const [key, value] of Object.entries(attributes)) element.setAttribute(key, value);
  if (parent) parent.appendChild(element);
  return element;
}

const defs = svgElement("defs", {}, svg);
Object.entries(DATA.edgeColours).forEach(([category, fill], i) => {
  const marker = svgElement("marker", {
    id: `arrow-${i}`, viewBox: "0 0 10 10", refX: "9", refY: "5", markerWidth: "7", markerHeight: "7",
    orient: "auto-start-reverse",
  }, defs);
  svgElement("path", { d: "M0,0 L10,5 L0,10 z", fill }, marker);
});
const markerOf = new Map(Object.keys(DATA.edgeColours).map((category, i) => [category, `url(#arrow-${i})`]));
const NODE_RADIUS = 14;
let shownKeyframe = -1;

function drawGraph(k) {
  if (k === shownKeyframe) return;
  shownKeyframe = k;
  for (const child of [...svg.childNodes]) if (child !== defs) svg.removeChild(child);
  const frame = DATA.keyframes[k];
  const edges = svgElement("g", {}, svg);
  const nodes = svgElement("g", {}, svg);
  const statuses = new Map();
  const used = new Set();
  for (const edge of frame.edges) {
    if (edge.source === edge.target) {
      statuses.set(edge.source, edge.categories.join(", "));
      continue;
    }
    const [x0, y0] = layout.get(edge.source);
    const [x1, y1] = layout.get(edge.target);
    const length = Math.hypot(x1 - x0, y1 - y0) || 1;
    const [ux, uy] = [(x1 - x0) / length, (y1 - y0) / length];
    edge.categories.forEach((category, i) => {
      used.add(category);
      const shift = (i - (edge.categories.length - 1) / 2) * 4; // parallel lines, one per category
      const [ox, oy] = [-uy * shift, ux * shift];
      const line = svgElement("line", {
        x1: x0 + ux * NODE_RADIUS + ox, y1: y0 + uy * NODE_RADIUS + oy,
        x2: x1 - ux * NODE_RADIUS + ox, y2: y1 - uy * NODE_RADIUS + oy,
        stroke: DATA.edgeColours[category] || "#555", "stroke-width": "1.6", "marker-end": markerOf.get(category) || "",
      }, edges);
      svgElement("title", {}, line).textContent = `${edge.source} ${category} ${edge.target}`;
    });
  }
  for (const node of frame.nodes) {
    const [x, y] = layout.get(node.id);
    const group = svgElement("g", { "data-id": node.id }, nodes);
    const fill = node.character ? CHARACTER_NODE : OBJECT_NODE;
    if (node.real) { // a real instance of a scene file: a square, virtual ones circles (the paper's Fig. 13)
      svgElement("rect", { x: x - NODE_RADIUS, y: y - NODE_RADIUS, width: 2 * NODE_RADIUS, height: 2 * NODE_RADIUS,
        fill, "data-real": "1" }, group);
    } else {
      svgElement("circle", { cx: x, cy: y, r: NODE_RADIUS, fill }, group);
    }
    const name = svgElement("text", { x, y: y + NODE_RADIUS + 11, "text-anchor": "middle", "font-size": "11" }, group);
    name.textContent = node.id;
    if (statuses.has(node.id)) {
      const status = svgElement("text", {
        x, y: y + NODE_RADIUS + 23, "text-anchor": "middle", "font-size": "10", "font-style": "italic", fill: "#555",
      }, group);
      status.textContent = statuses.get(node.id);
    }
  }
  const legend = $("legend");
  legend.replaceChildren();
  const entry = (fill, text, round) => {
    const span = document.createElement("span");
    const swatch = document.createElement("i");
    swatch.style.background = fill;
    if (round) Object.assign(swatch.style, { width: "10px", height: "10px", borderRadius: "50%" });
    span.append(swatch, text);
    legend.appendChild(span);
  };
  entry(CHARACTER_NODE, "character", true);
  entry(OBJECT_NODE, "object", true);
  if (frame.nodes.some((n) => n.real)) { entry("#777", "real", false); entry("#777", "virtual", true); }
  for (const category of Object.keys(DATA.edgeColours)) if (used.has(category)) entry(DATA.edgeColours[category], category);
}

// -- time, playback and the controls ----------------------------------------------------------------------------

const slider = $("timeline");
slider.max = String(DURATION);
const ticks = $("keyframe-ticks");
const keyButtons = KEY_TIMES.map((t, k) => {
  const option = document.createElement("option");
  option.value = String(t);
  ticks.appendChild(option);
  const button = document.createElement("button");
  button.type = "button";
  button.textContent = String(k + 1);
  button.title = `keyframe ${k + 1} at ${t.toFixed(2)} s`;
  button.addEventListener("click", () => { pause(); setTime(t); });
  $("keys").appendChild(button);
  return button;
});
$("title").textContent = DATA.label;
$("meta").textContent = `${DATA.venue} · ${DATA.instances.length} instances · ${KEY_TIMES.length} keyframes`
  + (DATA.source ? ` · ${DATA.source}` : "");

const stateRows = new Map();
for (const inst of DATA.instances) {
  const row = document.createElement("tr");
  const name = document.createElement("td");
  name.textContent = inst.real ? `${inst.id} (real)` : inst.id;
  const label = document.createElement("td");
  row.append(name, label);
  $("states").appendChild(row);
  stateRows.set(inst.id, { row, label });
}

let time = 0;
let playing = false;
let lastWall = null;
let current = new Map();

function setTime(t) {
  time = Math.min(DURATION, Math.max(0, Number(t) || 0));
  current = new Map(DATA.instances.map((inst) => [inst.id, sample(inst, time)]));
  for (const [id, s] of current) {
    const { group, figure } = objects.get(id);
    group.visible = s.visible;
    if (figure) {
      poseFigure(byId.get(id), figure, time);
      group.updateMatrixWorld(true);
    } else {
      const [x, y, z] = s.position;
      group.position.set(x, z, -y);
      group.rotation.y = s.yaw;
    }
    const { row, label } = stateRows.get(id);
    row.style.opacity = s.visible ? "1" : "0.35";
    label.textContent = s.visible ? s.label || "" : "(absent)";
  }
  const k = keyframeAt(time);
  const atKey = time <= HOLD_ENDS[k] + EPS;
  $("keyframe-title").textContent = atKey ? `keyframe ${k + 1} of ${KEY_TIMES.length}`
    : `keyframe ${k + 1} of ${KEY_TIMES.length} → ${Math.min(k + 2, KEY_TIMES.length)}`;
  keyButtons.forEach((button, i) => button.classList.toggle("on", i === k));
  drawGraph(k);
  slider.value = String(time);
  $("clock").textContent = `${time.toFixed(2)} / ${DURATION.toFixed(2)} s`;
  draw();
}

function draw() {
  placeCamera();
  if (renderer) renderer.render(scene, camera);
  if (current.size) placeTags(current);
}

function play() {
  if (time >= DURATION - EPS) setTime(0);
  playing = true;
  lastWall = null;
  $("play").textContent = "pause";
}

function pause() {
  playing = false;
  $("play").textContent = "play";
}

function tick(now) {
  if (playing) {
    const dt = lastWall === null ? 0 : (now - lastWall) / 1000;
    lastWall = now;
    let next = time + dt;
    // the animation itself rests on every keyframe (as in the paper's video); "stop at keyframes"
    // ends playback there instead, to read the graph
    const crossed = KEY_TIMES.find((t) => t > time + EPS && t <= next + EPS);
    if (crossed !== undefined && $("stop").checked) {
      next = crossed;
      pause();
    }
    if (next >= DURATION) {
      next = DURATION;
      pause();
    }
    setTime(next);
  }
  requestAnimationFrame(tick);
}

$("play").addEventListener("click", () => (playing ? pause() : play()));
slider.addEventListener("input", () => { pause(); setTime(slider.value); });
$("show-tags").addEventListener("change", draw);
window.addEventListener("keydown", (event) => {
  if (event.code === "Space" && event.target === document.body) {
    event.preventDefault();
    playing ? pause() : play();
  }
});

resize();
setTime(0);
requestAnimationFrame(tick);

// A small scripting and test hook. Positions are in the snippet's own z-up frame (metres).
window.snippetViewer = {
  duration: DURATION,
  keyframeTimes: KEY_TIMES.slice(),
  instances: DATA.instances.map((inst) => inst.id),
  webgl: renderer !== null,
  seek(t) { pause(); setTime(t); return time; },
  time: () => time,
  playing: () => playing,
  play,
  pause,
  keyframe: () => keyframeAt(time),
  instancePosition: (id) => (byId.has(id) ? sample(byId.get(id), time).position : null),
  instanceVisible: (id) => (byId.has(id) ? sample(byId.get(id), time).visible : null),
  label: (id) => (byId.has(id) ? sample(byId.get(id), time).label : null),
  graphNodes: () => [...svg.querySelectorAll("g[data-id]")].map((g) => g.getAttribute("data-id")),
  // an articulated figure's bones: their names, and each bone's world position now (z-up, metres)
  boneNames: (id) => (objects.get(id)?.figure ? objects.get(id).figure.bones.map((b) => b.name) : null),
  bones: (id) => {
    const figure = objects.get(id)?.figure;
    if (!figure) return null;
    figure.mesh.updateMatrixWorld(true);
    const p = new THREE.Vector3();
    return figure.bones.map((b) => { b.getWorldPosition(p); return [p.x, -p.z, p.y]; });
  },
  // the figure's world box as drawn (its skinned vertices) in the z-up frame: [x0, y0, z0, x1, y1, z1]
  figureBox: (id) => {
    const { group, figure } = objects.get(id) || {};
    if (!group) return null;
    group.updateMatrixWorld(true);
    const b = new THREE.Box3().setFromObject(figure ? figure.mesh : group.children[0], true);
    return [b.min.x, -b.max.z, b.min.y, b.max.x, -b.min.z, b.max.y];
  },
  // each wall piece's bounds in the snippet's z-up frame: [x0, y0, z0, x1, y1, z1]
  walls: () => wallMeshes.map((w) => {
    const b = new THREE.Box3().setFromObject(w);
    return [b.min.x, -b.max.z, b.min.y, b.max.x, -b.min.z, b.max.y];
  }),
};
document.body.dataset.ready = "true";
