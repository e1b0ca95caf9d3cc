// The play page of `snippet play` (section 7.3): the venue from above, the current keyframe description, the
// player's actions and the history. Everything comes from the local server's /api endpoints (app/interactive/play.py);
// nothing is fetched from anywhere else.
"use strict";

(() => {
  const SVG_NS = "http://www.w3.org/2000/svg";
  const CHARACTER = "#2f6fd0"; // blue nodes and characters (Fig. 3), as app/export/render.py draws them
  const OBJECT = "#d8413a"; // red nodes
  const FURNITURE_FILL = "#e9dcc6";
  const FURNITURE_EDGE = "#8a6f4d";
  const FURNITURE_TEXT = "#5a4630";
  const ITEM_FILL = "#f4b3ad";
  const BODY = "#12326b";
  const LEGS = "#a9c3ec"; // a character's bands below its torso, as app/export/frames.py paints them
  const HEAD = "#f08c00";
  const PLAYER = "#f2b705";
  const NEW = "#0a9a5c";
  const HOVER = "#0a9a5c";
  const FLOOR = "#fbfaf7";
  const NODE_RADIUS = 11;
  const MAX_QUEUED = 4; // key presses waiting for the server; a held key beyond this is dropped, not stored up

  const $ = (id) => document.getElementById(id);
  const canvas = $("view");
  const context = canvas.getContext("2d");
  const svg = $("graph");

  let state = null; // the server's last answer
  let before = null; // {nodes, edges} of the keyframe before the current one: what is new is drawn green
  let hover = new Set(); // ids the action under the mouse acts on
  let queue = Promise.resolve();
  let queued = 0;
  let view = null; // the world-to-canvas mapping of the last drawing

  // -- talking to the server ----------------------------------------------------------------------------------

  async function call(method, path, body) {
    let response;
    try {
      response = await fetch(path, {
        method, headers: body === undefined ? {} : { "Content-Type": "application/json" },
        body: body === undefined ? undefined : JSON.stringify(body),
      });
    } catch (error) {
      return { ok: false, message: "the server is not answering: is `snippet play` still running?" };
    }
    let data = null;
    try {
      data = await response.json();
    } catch (error) {
      return { ok: false, message: `the server answered ${response.status} without JSON` };
    }
    // 200: done; 409: refused, with the unchanged state and why; anything else: only a message
    if (response.status === 200 || response.status === 409) return { ok: response.status === 200, state: data };
    return { ok: false, message: data && data.message ? data.message : `the server answered ${response.status}` };
  }

  function enqueue(work) {
    if (queued >= MAX_QUEUED) return Promise.resolve(false);
    queued += 1;
    document.body.classList.add("busy");
    document.body.dataset.busy = "1";
    const done = queue.then(work).finally(() => {
      queued -= 1;
      if (queued === 0) {
        document.body.classList.remove("busy");
        document.body.dataset.busy = "";
        setButtonsEnabled(true);
      }
    });
    queue = done.catch(() => undefined);
    return done;
  }

  function answer(result) {
    if (result.state) apply(result.state);
    if (!result.ok) showMessage(result.state ? result.state.message : result.message, true);
    return result.ok;
  }

  function move(dx, dy) {
    return enqueue(async () => {
      if (!state) return false;
      const here = state.poses[state.player];
      const step = state.move_step;
      return answer(await call("POST", "/api/move", {
        x: here.x + dx * step, y: here.y + dy * step, body: Math.atan2(dy, dx),
      }));
    });
  }

  function act(action) {
    setButtonsEnabled(false);
    showMessage(`${describe(action)}…`, false, "info");
    return enqueue(async () => answer(await call("POST", "/api/step", { action })));
  }

  async function load() {
    const result = await call("GET", "/api/state");
    answer(result);
    document.body.dataset.ready = "1";
  }

  // -- the state on the page ----------------------------------------------------------------------------------

  function apply(next) {
    if (state && next.keyframe !== state.keyframe) {
      before = { nodes: new Set(state.nodes.map((n) => n.id)), edges: edgeKeys(state) };
    }
    state = next;
    document.title = `${state.label} (${state.venue}) — snippet play`;
    $("title").textContent = `${state.label} (${state.venue})`;
    $("keyframe").textContent = String(state.keyframe);
    document.body.dataset.keyframe = String(state.keyframe);
    $("player").textContent = state.player;
    $("held").textContent = state.held.length ? state.held.join(" and ") : "nothing";
    showMessage(state.message, Boolean(state.message));
    drawLast();
    drawActions();
    drawHistory();
    drawGraph();
    drawScene();
  }

  function showMessage(text, refused, kind) {
    const line = $("message");
    line.textContent = text || "Your move: walk with the keys, act with the buttons.";
    line.className = refused ? "refused" : text ? kind || "" : "info";
    line.dataset.refused = refused ? "1" : "";
  }

  function describe(action) {
    const found = state && state.actions.find((a) => sameAction(a, action));
    return found ? found.text : action.verb;
  }

  const ACTION_FIELDS = ["verb", "target", "item", "category", "edge", "into"];

  function actionOf(entry) { // the action as the server takes it: its fields, without index and text
    const out = {};
    for (const key of ACTION_FIELDS) if (entry[key] !== undefined && entry[key] !== null) out[key] = entry[key];
    return out;
  }

  function sameAction(a, b) {
    return ACTION_FIELDS.every((key) => (a[key] ?? null) === (b[key] ?? null));
  }

  function edgeKeys(s) {
    const out = new Set();
    for (const e of s.edges) for (const c of e.categories) out.add(`${e.source}|${e.target}|${c}`);
    return out;
  }

  function setButtonsEnabled(enabled) {
    for (const button of $("actions").querySelectorAll("button")) button.disabled = !enabled;
  }

  function drawLast() {
    const last = state.last;
    const box = $("last");
    box.textContent = "";
    if (!last) {
      box.append("keyframe 1 was drawn by the generator; pick an action to make the next one.");
      return;
    }
    const s = last.seconds;
    const bold = document.createElement("b");
    bold.textContent = last.action;
    box.append(`keyframe ${state.keyframe}: `, bold,
      ` — ${last.satisfied}/${last.total} constraints met — ${s.total.toFixed(2)} s ` +
      `(generate ${s.generate.toFixed(2)} s, pose ${s.instantiate.toFixed(2)} s)`);
    box.dataset.satisfied = String(last.satisfied);
    box.dataset.total = String(last.total);
    box.dataset.seconds = String(s.total);
  }

  function drawActions() {
    const box = $("actions");
    box.textContent = "";
    const groups = new Map();
    for (const entry of state.actions) {
      if (!groups.has(entry.verb)) groups.set(entry.verb, []);
      groups.get(entry.verb).push(entry);
    }
    for (const [verb, entries] of groups) {
      const row = document.createElement("div");
      row.className = "group";
      const name = document.createElement("span");
      name.className = "verb";
      name.textContent = verb;
      row.append(name);
      for (const entry of entries) {
        const button = document.createElement("button");
        button.type = "button";
        button.textContent = entry.verb === "wait" ? "wait (let the others act)" : entry.text;
        button.dataset.index = String(entry.index);
        button.dataset.verb = entry.verb;
        button.disabled = queued > 0;
        const ids = [entry.target, entry.item, entry.into].filter(Boolean);
        button.addEventListener("mouseenter", () => { hover = new Set(ids); drawScene(); });
        button.addEventListener("mouseleave", () => { hover = new Set(); drawScene(); });
        button.addEventListener("click", () => { hover = new Set(); act(actionOf(entry)); canvas.focus(); });
        row.append(button);
      }
      box.append(row);
    }
  }

  function drawHistory() {
    const list = $("history");
    list.textContent = "";
    state.history.forEach((line, k) => {
      const item = document.createElement("li");
      item.textContent = line;
      item.title = line;
      if (k === state.history.length - 1) item.className = "current";
      list.append(item);
    });
    list.scrollTop = list.scrollHeight;
  }

  // -- the venue from above (canvas) --------------------------------------------------------------------------

  function drawScene() {
    if (!state) return;
    const ratio = window.devicePixelRatio || 1;
    // a room of its own outline (x, y pairs): the canvas holds it about the origin, as it holds the rectangle
    const outline = state.outline;
    const reach = (axis) => 2 * Math.max(...outline.filter((_, i) => i % 2 === axis).map(Math.abs));
    const [roomX, roomY] = outline ? [reach(0), reach(1)] : state.room;
    const margin = 18;
    const width = canvas.clientWidth || 600;
    const scale = Math.min((width - 2 * margin) / roomX, (Math.max(window.innerHeight - 190, 260) - 2 * margin) / roomY);
    const height = Math.round(roomY * scale + 2 * margin);
    canvas.style.height = `${height}px`;
    canvas.width = Math.round(width * ratio);
    canvas.height = Math.round(height * ratio);
    const c = context;
    c.setTransform(ratio, 0, 0, ratio, 0, 0);
    c.clearRect(0, 0, width, height);
    view = { scale, cx: width / 2, cy: height / 2 };

    // the floor, with a metre grid
    const [x0, y0] = toCanvas(-roomX / 2, roomY / 2);
    let floor = null; // the outline's path: the floor's fill, the grid's clip and the walls' stroke
    if (outline) {
      floor = new Path2D();
      for (let i = 0; i < outline.length; i += 2) {
        const [px, py] = toCanvas(outline[i], outline[i + 1]);
        if (i) floor.lineTo(px, py); else floor.moveTo(px, py);
      }
      floor.closePath();
      c.save();
      c.fillStyle = FLOOR;
      c.fill(floor);
      c.clip(floor);
    } else {
      c.fillStyle = FLOOR;
      c.fillRect(x0, y0, roomX * scale, roomY * scale);
    }
    c.strokeStyle = "#e6e3dc";
    c.lineWidth = 1;
    for (let x = Math.ceil(-roomX / 2); x <= roomX / 2; x += 1) line(x, -roomY / 2, x, roomY / 2);
    for (let y = Math.ceil(-roomY / 2); y <= roomY / 2; y += 1) line(-roomX / 2, y, roomX / 2, y);
    if (floor) c.restore();
    c.strokeStyle = "#555";
    c.lineWidth = 2;
    if (floor) c.stroke(floor); else c.strokeRect(x0, y0, roomX * scale, roomY * scale);

    const statuses = new Map();
    for (const e of state.edges) if (e.source === e.target) statuses.set(e.source, e.categories.join(", "));
    const kinds = { furniture: [], item: [], character: [] };
    for (const node of state.nodes) if (state.poses[node.id]) (kinds[node.kind] || kinds.item).push(node);
    const held = new Set(state.held);

    for (const node of kinds.furniture) drawFurniture(node, statuses.get(node.id));
    // items lie on the floor or on furniture (z above 0): the higher are drawn later
    const items = kinds.item.slice().sort((a, b) => state.poses[a.id].z - state.poses[b.id].z);
    for (const node of kinds.character) drawCharacter(node, statuses.get(node.id));
    const names = new Map(); // items drawn on one spot (two in one hand) share one label
    for (const node of items) {
      const [x, y] = drawItem(node, held.has(node.id));
      const key = `${Math.round(x / 6)},${Math.round(y / 6)}`;
      if (!names.has(key)) names.set(key, { x, y, ids: [] });
      names.get(key).ids.push(node.id);
    }
    for (const { x, y, ids } of names.values()) {
      label(ids.join(", "), x, y, { font: "10.5px system-ui, sans-serif", colour: "#7a1f1a", align: "left" });
    }

    const me = state.poses[state.player];
    if (me) {
      const [px, py] = toCanvas(me.x, me.y);
      canvas.dataset.playerX = me.x.toFixed(4);
      canvas.dataset.playerY = me.y.toFixed(4);
      canvas.dataset.playerYaw = me.yaw.toFixed(4);
      canvas.dataset.playerPx = px.toFixed(1);
      canvas.dataset.playerPy = py.toFixed(1);
    }
  }

  function toCanvas(x, y) {
    return [view.cx + x * view.scale, view.cy - y * view.scale];
  }

  function line(xa, ya, xb, yb) {
    const [ax, ay] = toCanvas(xa, ya);
    const [bx, by] = toCanvas(xb, yb);
    context.beginPath();
    context.moveTo(ax, ay);
    context.lineTo(bx, by);
    context.stroke();
  }

  function placed(pose, lx, ly) { // a point of an instance's own frame, in the world
    const c = Math.cos(pose.yaw);
    const s = Math.sin(pose.yaw);
    return [pose.x + c * lx - s * ly, pose.y + s * lx + c * ly];
  }

  function footprintPath(node) {
    shapePath(state.categories[node.category].footprint, state.poses[node.id]);
  }

  function shapePath(footprint, pose) { // a footprint ({circle, offset} or {polygon}) of an instance's frame, posed
    const c = context;
    c.beginPath();
    if (footprint.polygon) {
      footprint.polygon.forEach(([lx, ly], i) => {
        const [x, y] = toCanvas(...placed(pose, lx, ly));
        if (i === 0) c.moveTo(x, y); else c.lineTo(x, y);
      });
      c.closePath();
    } else {
      const [x, y] = toCanvas(...placed(pose, footprint.offset[0], footprint.offset[1]));
      c.arc(x, y, Math.max(footprint.circle * view.scale, 3), 0, 2 * Math.PI);
    }
  }

  function label(text, x, y, options) {
    const c = context;
    c.font = options.font || "11px system-ui, sans-serif";
    c.textAlign = options.align || "center";
    c.textBaseline = "middle";
    c.lineWidth = 3;
    c.strokeStyle = "rgba(255,255,255,0.85)";
    c.strokeText(text, x, y);
    c.fillStyle = options.colour || "#222";
    c.fillText(text, x, y);
  }

  function drawFurniture(node, status) {
    const c = context;
    const pose = state.poses[node.id];
    footprintPath(node);
    c.fillStyle = FURNITURE_FILL;
    c.fill();
    c.setLineDash(node.real ? [5, 3] : []); // real instances (section 7.4): dashed, and said so in the label
    c.strokeStyle = hover.has(node.id) ? HOVER : FURNITURE_EDGE;
    c.lineWidth = hover.has(node.id) ? 3 : 1.4;
    c.stroke();
    c.setLineDash([]);
    const [x, y] = toCanvas(pose.x, pose.y);
    label(node.id, x, y - (status ? 6 : 0), { colour: FURNITURE_TEXT });
    if (status) label(status, x, y + 7, { font: "italic 10.5px system-ui, sans-serif", colour: "#8a3b00" });
  }

  function drawItem(node, isHeld) {
    const c = context;
    const pose = state.poses[node.id];
    const me = state.poses[state.player];
    const [x, y] = toCanvas(pose.x, pose.y);
    if (isHeld && me) { // what the player holds, tied to their hand
      const [px, py] = toCanvas(me.x, me.y);
      c.strokeStyle = PLAYER;
      c.lineWidth = 2;
      c.beginPath();
      c.moveTo(px, py);
      c.lineTo(x, y);
      c.stroke();
    }
    footprintPath(node);
    c.fillStyle = ITEM_FILL;
    c.fill();
    c.strokeStyle = hover.has(node.id) ? HOVER : OBJECT;
    c.lineWidth = hover.has(node.id) ? 3 : 1.5;
    c.setLineDash(node.real ? [3, 2] : []);
    c.stroke();
    c.setLineDash([]);
    return [x + Math.max(4, state.categories[node.category].footprint.circle * view.scale || 4) + 3, y];
  }

  function drawCharacter(node, status) {
    const c = context;
    const pose = state.poses[node.id];
    const isPlayer = node.id === state.player;
    const category = state.categories[node.category];
    // drawn as the bands the independent check measures (app/check.py): the torso solid, the others (legs, a
    // sitter's knees) lighter and beneath, so that bodies drawn apart are apart by the check; no bands: the footprint
    const bands = category.bands || [];
    const torso = bands.find((b) => b.torso) || category.footprint;
    const radius = (torso.circle || 0.2) * view.scale;
    const [x, y] = toCanvas(...(torso.circle ? placed(pose, torso.offset[0], torso.offset[1]) : [pose.x, pose.y]));
    if (isPlayer && state.reach) { // where the player can act: the footprint of a target within reach
      c.beginPath();
      c.arc(x, y, state.reach * view.scale, 0, 2 * Math.PI);
      c.setLineDash([4, 4]);
      c.strokeStyle = "rgba(242,183,5,0.9)";
      c.lineWidth = 1.2;
      c.stroke();
      c.setLineDash([]);
    }
    for (const band of bands) {
      if (band.torso) continue;
      shapePath(band, pose);
      c.fillStyle = LEGS;
      c.fill();
      c.lineWidth = 0.8;
      c.strokeStyle = CHARACTER;
      c.stroke();
    }
    shapePath(torso, pose);
    c.fillStyle = isPlayer ? "#5b8fe6" : CHARACTER;
    c.fill();
    c.lineWidth = isPlayer ? 4 : hover.has(node.id) ? 3 : 1.5;
    c.strokeStyle = isPlayer ? PLAYER : hover.has(node.id) ? HOVER : BODY;
    c.setLineDash(node.real ? [4, 3] : []);
    c.stroke();
    c.setLineDash([]);
    // the body's direction (a nose inside the torso, its tip at the front rim) and the head's (a line from the
    // centre); screen y points down
    const body = -pose.yaw;
    const [cb, sb] = [Math.cos(body), Math.sin(body)];
    c.beginPath();
    c.moveTo(x + 0.95 * radius * cb, y + 0.95 * radius * sb);
    c.lineTo(x + 0.4 * radius * cb - 0.5 * radius * sb, y + 0.4 * radius * sb + 0.5 * radius * cb);
    c.lineTo(x + 0.4 * radius * cb + 0.5 * radius * sb, y + 0.4 * radius * sb - 0.5 * radius * cb);
    c.closePath();
    c.fillStyle = BODY;
    c.fill();
    const head = -(pose.yaw + (pose.head || 0));
    c.beginPath();
    c.moveTo(x, y);
    c.lineTo(x + Math.cos(head) * radius * 1.9, y + Math.sin(head) * radius * 1.9);
    c.strokeStyle = HEAD;
    c.lineWidth = 2.5;
    c.stroke();
    const name = isPlayer ? `${node.id} (you)` : node.id;
    label(name, x, y - radius - 9, { font: isPlayer ? "bold 12px system-ui, sans-serif" : undefined, colour: BODY });
    if (status) label(status, x, y + radius + 9, { font: "italic 10.5px system-ui, sans-serif", colour: "#444" });
  }

  // -- the keyframe description (SVG) -------------------------------------------------------------------------

  function svgElement(name, attributes, parent) {
    const element = document.createElementNS(SVG_NS, name);
    for (const [key, value] of Object.entries(attributes)) element.setAttribute(key, String(value));
    if (parent) parent.append(element);
    return element;
  }

  function layoutGraph() {
    // the nodes on a circle, so that no edge (a chord) runs through a node; in an order that keeps an item
    // beside what holds or carries it: the characters (the player first) each with what it holds, then each
    // furniture with what lies on or in it, then the rest
    const holder = new Map();
    const support = new Map();
    for (const e of state.edges) {
      if (e.source === e.target) continue;
      if (e.categories.includes("hold")) holder.set(e.target, e.source);
      if (e.categories.includes("above") || e.categories.includes("inside")) support.set(e.source, e.target);
    }
    const byId = (a, b) => a.id.localeCompare(b.id, undefined, { numeric: true });
    const characters = state.nodes.filter((n) => n.kind === "character")
      .sort((a, b) => (b.id === state.player) - (a.id === state.player) || byId(a, b));
    const furniture = state.nodes.filter((n) => n.kind === "furniture").sort(byId);
    const others = state.nodes.filter((n) => n.kind !== "character" && n.kind !== "furniture").sort(byId);
    const order = [];
    const placedIds = new Set();
    const put = (node) => { if (!placedIds.has(node.id)) { placedIds.add(node.id); order.push(node); } };
    const withTheirs = (anchor, map) => {
      put(anchor);
      for (const node of others) if (map.get(node.id) === anchor.id) put(node);
    };
    for (const node of characters) withTheirs(node, holder);
    for (const node of furniture) withTheirs(node, support);
    for (const node of others) put(node);
    const count = order.length;
    const radius = Math.max(105, (count * 44) / (2 * Math.PI));
    const side = 112; // room for the labels outside the circle
    const width = 2 * (radius + side);
    const height = 2 * (radius + 34);
    const positions = new Map();
    const angles = new Map();
    order.forEach((node, i) => {
      const angle = -Math.PI / 2 + (2 * Math.PI * i) / Math.max(count, 1); // from the top, clockwise
      angles.set(node.id, angle);
      positions.set(node.id, [width / 2 + radius * Math.cos(angle), height / 2 + radius * Math.sin(angle)]);
    });
    return { positions, angles, width, height };
  }

  function drawGraph() {
    const { positions, angles, width, height } = layoutGraph();
    svg.textContent = "";
    svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
    const colours = state.edge_colours || {};
    const defs = svgElement("defs", {}, svg);
    const markers = new Map();
    const markerFor = (colour) => {
      if (!markers.has(colour)) {
        const id = `arrow-${markers.size}`;
        const marker = svgElement("marker", { id, viewBox: "0 0 10 10", refX: 9, refY: 5, markerWidth: 6,
          markerHeight: 6, orient: "auto-start-reverse" }, defs);
        svgElement("path", { d: "M0,0 L10,5 L0,10 z", fill: colour }, marker);
        markers.set(colour, id);
      }
      return `url(#${markers.get(colour)})`;
    };
    const haloLayer = svgElement("g", {}, svg);
    const edgeLayer = svgElement("g", {}, svg);
    const nodeLayer = svgElement("g", {}, svg);
    const statuses = new Map();
    const used = new Map(); // category -> colour, for the legend
    let newEdges = 0;
    const oldEdges = before ? before.edges : null;
    for (const e of state.edges) {
      const fresh = oldEdges ? e.categories.filter((c) => !oldEdges.has(`${e.source}|${e.target}|${c}`)) : [];
      if (e.source === e.target) {
        statuses.set(e.source, e.categories.map((c) => ({ text: c, fresh: fresh.includes(c) })));
        continue;
      }
      const [xa, ya] = positions.get(e.source);
      const [xb, yb] = positions.get(e.target);
      const length = Math.hypot(xb - xa, yb - ya) || 1;
      const [ux, uy] = [(xb - xa) / length, (yb - ya) / length];
      const bend = 6; // a slight bend: the edges u-v and v-u do not overlap
      e.categories.forEach((category, i) => {
        const shift = (i - (e.categories.length - 1) / 2) * 4; // one parallel line per category
        const [ox, oy] = [-uy * shift, ux * shift];
        const [mx, my] = [(xa + xb) / 2 - uy * bend + ox, (ya + yb) / 2 + ux * bend + oy];
        const start = [xa + ux * NODE_RADIUS + ox, ya + uy * NODE_RADIUS + oy];
        const end = [xb - ux * (NODE_RADIUS + 2) + ox, yb - uy * (NODE_RADIUS + 2) + oy];
        const d = `M${start[0].toFixed(1)},${start[1].toFixed(1)} Q${mx.toFixed(1)},${my.toFixed(1)} ` +
          `${end[0].toFixed(1)},${end[1].toFixed(1)}`;
        const colour = colours[category] || "#666";
        used.set(category, colour);
        const isNew = fresh.includes(category);
        if (isNew) {
          newEdges += 1;
          svgElement("path", { d, fill: "none", stroke: NEW, "stroke-opacity": 0.3, "stroke-width": 6,
            "stroke-linecap": "round" }, haloLayer);
        }
        const path = svgElement("path", {
          d, fill: "none", stroke: colour, "stroke-width": isNew ? 2.2 : 1.5, "marker-end": markerFor(colour),
          "data-edge": `${e.source}|${category}|${e.target}`, ...(isNew ? { "data-new": "1" } : {}),
        }, edgeLayer);
        svgElement("title", {}, path).textContent = `${e.source} ${category} ${e.target}`;
      });
    }
    const newNodes = before ? state.nodes.filter((n) => !before.nodes.has(n.id)).map((n) => n.id) : [];
    for (const node of state.nodes) {
      const [x, y] = positions.get(node.id);
      const fresh = newNodes.includes(node.id);
      const group = svgElement("g", { "data-id": node.id, "data-kind": node.kind,
        ...(node.real ? { "data-real": "1" } : {}), ...(fresh ? { "data-new": "1" } : {}) }, nodeLayer);
      const fill = node.kind === "character" ? CHARACTER : OBJECT;
      const ring = fresh ? NEW : node.id === state.player ? PLAYER : "white";
      const ringWidth = fresh || node.id === state.player ? 3 : 1.5;
      if (node.real) { // real instances are squares, virtual ones circles (the paper's Fig. 13)
        svgElement("rect", { x: x - NODE_RADIUS, y: y - NODE_RADIUS, width: 2 * NODE_RADIUS, height: 2 * NODE_RADIUS,
          fill, stroke: ring, "stroke-width": ringWidth }, group);
      } else {
        svgElement("circle", { cx: x, cy: y, r: NODE_RADIUS, fill, stroke: ring, "stroke-width": ringWidth }, group);
      }
      svgElement("title", {}, group).textContent = `${node.id}: ${node.category}${node.real ? " (real)" : ""}`;
      // the name (and statuses) outside the circle, on the node's side of it
      const angle = angles.get(node.id);
      const [cx, cy] = [Math.cos(angle), Math.sin(angle)];
      const middle = Math.abs(cx) < 0.1; // only the nodes at the very top and bottom: their neighbours are beside
      const anchor = middle ? "middle" : cx > 0 ? "start" : "end";
      const lx = x + cx * (NODE_RADIUS + 5);
      const ly = y + cy * (NODE_RADIUS + 5) + (middle ? (cy > 0 ? 8 : -14) : 0);
      const name = svgElement("text", { x: lx, y: ly, "text-anchor": anchor, "dominant-baseline": "middle",
        "font-size": 10.5, "font-weight": fresh || node.id === state.player ? "bold" : "normal",
        fill: fresh ? NEW : "#222", stroke: "white", "stroke-width": 3, "paint-order": "stroke" }, group);
      name.textContent = node.id === state.player ? `${node.id} (you)` : node.id;
      const status = statuses.get(node.id);
      if (status) {
        const text = svgElement("text", { x: lx, y: ly + 11, "text-anchor": anchor, "dominant-baseline": "middle",
          "font-size": 9.5, "font-style": "italic", fill: "#555", stroke: "white", "stroke-width": 3,
          "paint-order": "stroke" }, group);
        status.forEach((s, i) => {
          const span = svgElement("tspan", { fill: s.fresh ? NEW : "#555" }, text);
          span.textContent = (i ? ", " : "") + s.text;
        });
      }
    }
    $("graph-title").textContent = `Keyframe description ${state.keyframe}`;
    const legend = $("legend");
    legend.textContent = "";
    for (const [category, colour] of [...used].sort()) {
      const entry = document.createElement("span");
      entry.className = "edge";
      const swatch = document.createElement("i");
      swatch.style.background = colour;
      entry.append(swatch, category);
      legend.append(entry);
    }
    const notes = document.createElement("div");
    notes.textContent = "● character (blue), object (red) · ○ virtual, □ real (Fig. 13) · statuses in italics" +
      (newNodes.length || newEdges ? " · green: new in this keyframe" : "");
    legend.append(notes);
  }

  // -- input ----------------------------------------------------------------------------------------------------

  const KEYS = {
    ArrowUp: [0, 1], ArrowDown: [0, -1], ArrowLeft: [-1, 0], ArrowRight: [1, 0],
    w: [0, 1], s: [0, -1], a: [-1, 0], d: [1, 0], W: [0, 1], S: [0, -1], A: [-1, 0], D: [1, 0],
  };

  document.addEventListener("keydown", (event) => {
    if (event.ctrlKey || event.metaKey || event.altKey) return; // the browser's own shortcuts
    const direction = KEYS[event.key];
    if (!direction) return;
    const focus = document.activeElement;
    if (focus && focus.tagName === "BUTTON" && event.key.length === 1) focus.blur();
    event.preventDefault(); // the arrows would scroll the page
    move(direction[0], direction[1]);
  });

  window.addEventListener("resize", () => drawScene());

  window.snippetPlay = {
    state: () => state,
    playerPosition: () => (state ? [state.poses[state.player].x, state.poses[state.player].y] : null),
    graphNodes: () => [...svg.querySelectorAll("g[data-id]")].map((g) => g.getAttribute("data-id")),
    newNodes: () => [...svg.querySelectorAll("g[data-id][data-new]")].map((g) => g.getAttribute("data-id")),
    act,
    move,
    idle: () => queued === 0,
  };

  load();
  canvas.focus();
})();
