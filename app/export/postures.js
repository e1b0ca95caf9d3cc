// Lying figures (appended to viewer.js by app/export/viewer.py, in the same module, only for a snippet where a
// character lies in bed: the page of every other snippet stays as it was). An instance with `recline` (per
// sample: 1 lying, 0 upright, between while it gets up or lies down) is tipped back about its left-right axis
// by recline × 90°, its head towards its back, turning about its feet: half its length ahead of its pose's
// position (the body's centre on the mattress) and half its depth up (DATA.categories[c].lying), as the glTF
// export does (app/export/gltf.py, reclined).

const RECLINED = DATA.instances.filter((inst) => inst.recline);
const UPRIGHT = new Map(RECLINED.map((inst) => [inst.id, objects.get(inst.id).height])); // for the labels' height

function reclineAt(inst, t) {
  const [i, j, f] = bracket(t);
  return inst.recline[i] * (1 - f) + inst.recline[j] * f;
}

function layDown() {
  for (const inst of RECLINED) {
    const s = current.get(inst.id);
    if (!s) continue;
    const { group } = objects.get(inst.id);
    const r = reclineAt(inst, time);
    const [half, rise] = DATA.categories[inst.category].lying;
    const [x, y, z] = s.position;
    const bx = x + Math.cos(s.yaw) * half * r;
    const by = y + Math.sin(s.yaw) * half * r;
    group.position.set(bx, z + rise * r, -by);
    // three's "YXZ": the tip about the body's own axis first, then the turn about +Y (the glTF's yaw ∘ tilt)
    group.rotation.set(0, s.yaw, r * Math.PI / 2, "YXZ");
    // its label over the figure as it is: over the lying body, not 1.6 m above the bed
    objects.get(inst.id).height = UPRIGHT.get(inst.id) * (1 - r) + 2 * rise * r;
  }
}

const drawUpright = draw;
draw = function drawLaidDown() { // every draw (a new time, a camera move) lays the figures down first
  layDown();
  drawUpright();
};
setTime(time);

// the figure's world box in the snippet's z-up frame, [x0, y0, z0, x1, y1, z1], and how far it is laid down
window.snippetViewer.figure = (id) => {
  if (!objects.has(id)) return null;
  const { group } = objects.get(id);
  group.updateMatrixWorld(true);
  const b = new THREE.Box3().setFromObject(group.children[0]);
  return [b.min.x, -b.max.z, b.min.y, b.max.x, -b.min.z, b.max.y];
};
window.snippetViewer.recline = (id) => {
  const inst = byId.get(id);
  return inst && inst.recline ? reclineAt(inst, time) : 0;
};
