"""The browser viewer: one self-contained HTML file that plays a snippet in 3D (three.js).

The page needs no network when it is viewed: three.js (read from ``node_modules/three`` when the page
is made) is inlined as ES modules through an import map of ``data:`` URLs, and the snippet travels as
JSON inside the page — the venue's floor, each category's mesh (the same extruded height bands as the
glTF export), the animation samples of :func:`app.animation.animate` and the keyframe graphs.

Playback pauses at each keyframe, as in the paper's video, while the side panel shows that
keyframe's graph (characters blue, objects red, edges coloured by category, statuses under their
node) and every instance's animation label. Each character is an articulated figure, a three.js ``SkinnedMesh``
on the skeleton of :mod:`app.export.skeleton` (its rig, its skinned body, and per sample the hips' place and every
bone's rotation, slerped between samples), so it stands, walks, sits, lies, holds and gestures as the glTF, BVH and
USD files have it. The page exposes ``window.snippetViewer`` (``seek(t)``, ``instancePosition(id)``,
``keyframe()``, ``bones(id)``, ``figureBox(id)``, ...) for tests and scripting. A room of its own outline (an L)
brings ``outline.js`` (appended to the viewer's module only then): the floor and its half-metre grid follow the
outline, not its bounding box.
"""

from __future__ import annotations

import base64
import json
import json.encoder
import math
import os
from importlib import resources
from pathlib import Path

import numpy as np

from app.export import gltf, skeleton
from snippet.errors import UserError
from snippet.model import Snippet
from snippet.resources import shipped_root

ROOT = shipped_root()  # the checkout in a source or editable install, where `make install` puts node_modules
THREE_ENV = "SNIPPET_THREE"  # a folder holding three's package (node_modules/three), to override the search
CORE_IMPORT = "'./three.core.js'"
# edge categories get colours from this palette, in the spec's sorted category order (no blue or red:
# those are the node colours of the paper's figures)
EDGE_PALETTE = ("#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f",
                "#d4a017", "#006d5b", "#a0522d", "#6a3d9a")


# -- three.js ---------------------------------------------------------------------------------------------------


def find_three() -> Path:
    """The installed three.js package folder (the one holding ``build/three.module.js``).

    Looked for in ``$SNIPPET_THREE``, then ``node_modules/three`` beside this checkout (``make install`` runs
    ``npm ci`` there), then in the working directory's ``node_modules``.
    """
    candidates = []
    if os.environ.get(THREE_ENV):
        candidates.append(Path(os.environ[THREE_ENV]))
    candidates += [ROOT / "node_modules" / "three", Path.cwd() / "node_modules" / "three"]
    for folder in candidates:
        if (folder / "build" / "three.module.js").is_file():
            return folder
    looked = ", ".join(str(c) for c in dict.fromkeys(candidates))
    raise UserError(f"three.js is not installed (looked in {looked}): run `make install` (or `npm ci`) in the "
                    f"repository root, or set {THREE_ENV} to a folder holding three's package")


def three_import_map(folder: Path | None = None) -> dict:
    """An import map whose ``three`` is the installed three.js as a ``data:`` URL module.

    three 0.16x+ splits the library into ``three.module.js`` and ``three.core.js``; a module at a ``data:``
    URL cannot import a relative path, so the core is mapped to the bare name ``three/core`` and the one
    import of it rewritten.
    """
    folder = folder or find_three()
    build = folder / "build"
    try:
        module = (build / "three.module.js").read_text(encoding="utf-8")
        core = (build / "three.core.js").read_text(encoding="utf-8") if CORE_IMPORT in module else None
    except OSError as error:
        raise UserError(f"cannot read three.js in {build}: {error.strerror or error}") from None
    imports = {}
    if core is not None:
        module = module.replace(f"from {CORE_IMPORT}", "from 'three/core'")
        if CORE_IMPORT in module:
            raise UserError(f"{build / 'three.module.js'}: an unexpected layout (three.core.js is loaded in a way "
                            "this viewer does not know); install the three version of package-lock.json")
        imports["three/core"] = _data_url(core)
    imports["three"] = _data_url(module)
    return {"imports": dict(sorted(imports.items()))}


def _data_url(source: str) -> str:
    return "data:text/javascript;base64," + base64.b64encode(source.encode("utf-8")).decode("ascii")


# -- the snippet as page data -----------------------------------------------------------------------------------


def _mesh_data(part: gltf.MeshPart) -> dict:
    return {"positions": _rounded(gltf.to_y_up(part.positions)), "normals": _rounded(gltf.to_y_up(part.normals)),
            "indices": np.asarray(part.indices).reshape(-1).tolist()}


class _Floats:
    """A flat array of rounded floats in the page's data (:func:`_rounded`): a JSON list of them, written by
    :func:`_json` at a fraction of what ``json.dumps`` of the list takes (``tolist`` and ``repr`` of every one of
    hundreds of thousands of samples), with the same bytes."""

    __slots__ = ("values",)

    def __init__(self, values: np.ndarray):
        self.values = values

    def tolist(self) -> list[float]:
        return self.values.tolist()

    def json(self) -> str:
        """``json.dumps(self.tolist(), separators=(",", ":"), allow_nan=False)``: each number as ``repr`` writes
        it (what json writes of a float), each distinct one ``repr``-ed once: a page's samples repeat (an instance at
        rest, a body's vertices), a 70 000-sample run's page has some 18 000 distinct numbers in 740 000."""
        values = self.values
        if not np.isfinite(values).all():
            raise ValueError("Out of range float values are not JSON compliant")
        if len(values) < 256:
            return "[" + ",".join(map(repr, values.tolist())) + "]"
        # (no -0.0 among them, which np.unique would merge with 0.0: _rounded adds 0.0 to every number)
        distinct, inverse = np.unique(values, return_inverse=True)
        texts = np.array([repr(v) for v in distinct.tolist()], dtype=object)
        return "[" + ",".join(texts[inverse.reshape(-1)].tolist()) + "]"


def _rounded(array, digits: int = 4) -> _Floats:
    # a fixed precision keeps the page small and its bytes stable across platforms' last-bit differences
    # (+ 0.0: a rounded -0.0 written as 0.0, as every zero is)
    return _Floats(np.round(np.asarray(array, dtype=float).reshape(-1), digits) + 0.0)


def _plain(data):
    """The page's data with every :class:`_Floats` a list: plain JSON-ready data."""
    if isinstance(data, dict):
        return {k: _plain(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_plain(v) for v in data]
    return data.tolist() if isinstance(data, _Floats) else data


def _json(data) -> str:
    """``json.dumps(_plain(data), separators=(",", ":"), ensure_ascii=False, allow_nan=False)``, the same bytes,
    its :class:`_Floats` written by :meth:`_Floats.json` and the rest by json (a list whose first item is a number
    or a string: the whole list at once)."""
    if isinstance(data, _Floats):
        return data.json()
    if isinstance(data, dict):
        if not all(isinstance(k, str) for k in data):
            raise TypeError("the page's data has string keys only")
        return "{" + ",".join(f"{_string(k)}:{_json(v)}" for k, v in data.items()) + "}"
    if isinstance(data, str):
        return _string(data)
    if isinstance(data, list) and data and isinstance(data[0], (dict, list, _Floats)):
        return "[" + ",".join(_json(v) for v in data) + "]"
    try:
        return _dumps(data)
    except TypeError:  # a list of numbers that holds a _Floats further on
        return "[" + ",".join(_json(v) for v in data) + "]"


def _dumps(data) -> str:
    return json.dumps(data, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


_string = json.encoder.encode_basestring  # a str as json.dumps(..., ensure_ascii=False) writes it


def _hex(colour) -> list[float]:
    return [round(float(c), 4) for c in colour[:3]]


def edge_colours(spec) -> dict[str, str]:
    """A colour per interaction category, fixed by the spec (the same category, the same colour, in any snippet).

    >>> from dsl.spec import load_spec
    >>> edge_colours(load_spec("specs/restaurant.yaml"))["above"]
    '#2ca02c'
    """
    names = sorted(name for name, edge in spec.edges.items() if not edge.is_self)
    return {name: EDGE_PALETTE[i % len(EDGE_PALETTE)] for i, name in enumerate(names)}


def _quaternions_y_up(quats: np.ndarray) -> np.ndarray:
    # the same turn in three's y-up frame: the axis mapped as a point is, (x, y, z) -> (x, z, -y)
    quats = np.asarray(quats, dtype=float)
    return np.stack([quats[..., 0], quats[..., 2], -quats[..., 1], quats[..., 3]], axis=-1)


def _rig_data(rig, body) -> dict:
    """A character category's skeleton and skinned body for three.js: bones, parents, rest offsets (y-up) and the
    body mesh with four bone indices and weights per vertex (:func:`app.export.skeleton.body_mesh`)."""
    return {"bones": list(rig.bones), "parents": [int(p) for p in rig.parents],
            "offsets": _rounded(gltf.to_y_up(np.asarray(rig.offsets, dtype=float))),
            "skin": {"positions": _rounded(gltf.to_y_up(body.positions)),
                     "normals": _rounded(gltf.to_y_up(body.normals)),
                     "indices": np.asarray(body.indices).reshape(-1).tolist(),
                     "joints": np.asarray(body.joints).reshape(-1).tolist(),
                     "weights": _rounded(body.weights)}}


def _motion_data(motion) -> dict:
    """One character's skeleton over the animation: the hips' world position (y-up) and every bone's local
    rotation (y-up quaternions x, y, z, w) per sample; absent samples take the nearest present one."""
    visible = np.asarray(motion.visible, dtype=bool)
    rotations = np.asarray(motion.rotations, dtype=float)
    if visible.any() and not visible.all():
        present = np.flatnonzero(visible)
        rotations = rotations[gltf.nearest_of(present, np.arange(len(rotations)))]
    # (three's Quaternion.slerpFlat turns the short way between two samples whatever their signs)
    return {"root": _rounded(gltf.to_y_up(gltf.fill_hidden(motion.root, visible))),
            "rotations": _rounded(_quaternions_y_up(rotations))}


def viewer_data(snippet: Snippet, spec, animation, motions: dict | None = None) -> dict:
    """Everything the page shows, as plain JSON-ready data (positions in the project's z-up frame; the characters'
    skeletons in three's y-up one). ``motions``: the characters' :func:`app.export.skeleton.motions` of
    ``animation``, made here when not given."""
    return _plain(_page_data(snippet, spec, animation, motions))


def _page_data(snippet: Snippet, spec, animation, motions: dict | None = None) -> dict:
    """:func:`viewer_data`, its float samples :class:`_Floats`."""
    if snippet.venue != spec.venue:
        raise UserError(f"the snippet is for venue {snippet.venue!r}, the spec ({spec.path}) for {spec.venue!r}")
    times = np.asarray(animation.times, dtype=float)
    keyframe_times = np.asarray(animation.keyframe_times, dtype=float)
    if len(keyframe_times) != len(snippet.keyframes):
        raise ValueError(f"{len(keyframe_times)} keyframe times for {len(snippet.keyframes)} keyframes")
    hold_ends = keyframe_times.copy()
    frames = getattr(animation, "keyframe_frames", None)
    if frames is not None:  # the last sample of each keyframe's hold (animate() rests on every keyframe)
        hold_ends = times[np.minimum(np.asarray(frames) + max(getattr(animation, "hold_frames", 1), 1) - 1,
                                     len(times) - 1)]
    character_names = sorted(name for name, c in spec.categories.items() if c.is_character)
    if motions is None:
        motions = skeleton.motions(snippet, spec, animation)
    categories, label_names, instances = {}, [], []
    real = snippet.fixed_ids
    for node_id, track in animation.tracks.items():
        if track.category not in spec.categories:
            raise UserError(f"{spec.path}: no category {track.category!r} in venue {spec.venue!r} "
                            f"(it has: {', '.join(sorted(spec.categories))})")
        category = spec.categories[track.category]
        if track.category not in categories:
            entry = {"kind": category.kind, "height": round(category.height, 4)}
            if category.is_character:  # an articulated figure: a three.js SkinnedMesh
                colour = gltf.CHARACTER_COLOURS[character_names.index(track.category) % len(gltf.CHARACTER_COLOURS)]
                rig = motions[node_id].rig
                entry.update(colour=_hex(colour), **_rig_data(rig, skeleton.body_mesh(rig)))
            else:
                entry["body"] = _mesh_data(gltf.category_parts(category))
                entry["colour"] = _hex(gltf.FURNITURE_COLOUR if category.kind == "furniture" else gltf.ITEM_COLOUR)
            categories[track.category] = entry
        visible = np.asarray(track.visible, dtype=bool)
        labels = []
        for label in track.labels:
            label = label or ""
            if label not in label_names:
                label_names.append(label)
            labels.append(label_names.index(label))
        instances.append({
            "id": node_id, "category": track.category, "kind": track.kind,
            **({"real": True} if node_id in real else {}),
            "positions": _rounded(gltf.fill_hidden(track.positions, visible)),
            "yaw": _rounded(gltf.fill_hidden(track.yaw, visible)),
            "head": _rounded(gltf.fill_hidden(track.head, visible)),
            "visible": [int(v) for v in visible], "labels": labels,
            # a character's skeleton samples: its posture (sitting, lying, walking ...) is in the bones' rotations
            **(_motion_data(motions[node_id]) if category.is_character else {})})
    keyframes = []
    for frame in snippet.keyframes:
        keyframes.append({"nodes": [{"id": n.id, "category": n.category,
                                     "character": spec.categories[n.category].is_character,
                                     **({"real": True} if n.fixed else {})} for n in frame.nodes],
                          "edges": [{"source": e.source, "target": e.target, "categories": sorted(e.categories)}
                                    for e in frame.edges]})
    return {"label": snippet.label, "venue": snippet.venue, "source": snippet.source,
            "room": [float(x) for x in spec.room_size], "floorColour": _hex(gltf.FLOOR_COLOUR),
            "walls": [_rounded(outline.reshape(-1)) for outline in gltf.wall_outlines(spec)],
            "wallColour": _hex(gltf.WALL_COLOUR), "wallHeight": gltf.WALL_HEIGHT,
            "times": _rounded(times), "keyframeTimes": _rounded(keyframe_times), "holdEnds": _rounded(hold_ends),
            "categories": categories, "instances": instances, "labelNames": label_names,
            "keyframes": keyframes, "edgeColours": edge_colours(spec),
            **({"outline": _rounded(np.asarray(spec.room.outline(), dtype=float).reshape(-1)),
                "floorGrid": _rounded(floor_grid(spec.room))} if spec.room.shaped else {})}


def floor_grid(room, step: float = 0.5) -> np.ndarray:
    """The half-metre lines over a room's floor as segment ends ``(x0, y0, x1, y1)`` per row: each line at a
    multiple of ``step`` across the outline's bounding box, cut where it leaves the outline (an L's notch has
    none).

    >>> from dsl.geometry import Room
    >>> lines = floor_grid(Room((2.0, 2.0), corners=((-1, -1), (1, -1), (1, 0), (0, 0), (0, 1), (-1, 1))), 1.0)
    >>> lines.tolist()[:3]     # x = -1 and x = 0 run the room's height, x = 1 only along the notch's edge
    [[-1.0, -1.0, -1.0, 1.0], [0.0, -1.0, 0.0, 1.0], [1.0, -1.0, 1.0, 0.0]]
    """
    corners = np.asarray(room.outline(), dtype=float)
    x0, y0, x1, y1 = room.bounds
    out = []
    for axis, low, high in ((0, x0, x1), (1, y0, y1)):
        for c in np.arange(math.ceil(low / step - 1e-9), math.floor(high / step + 1e-9) + 1) * step:
            # where the line at c crosses the outline's edges, pieces alternately inside and outside
            a, b = corners[:, axis], np.roll(corners[:, axis], -1)
            p, q = corners[:, 1 - axis], np.roll(corners[:, 1 - axis], -1)
            hits = []
            for ai, bi, pi, qi in zip(a, b, p, q, strict=True):
                if ai == bi:  # along the line or parallel to it: the neighbours' crossings count
                    continue
                t = (c - ai) / (bi - ai)
                if 0.0 <= t <= 1.0:
                    hits.append(pi + t * (qi - pi))
            hits = sorted(set(round(h, 9) for h in hits))
            pieces: list[list[float]] = []  # the stretches between crossings that lie on the floor, joined up
            for start, end in zip(hits, hits[1:], strict=False):
                if room.contains((c, (start + end) / 2) if axis == 0 else ((start + end) / 2, c)):
                    if pieces and pieces[-1][1] == start:
                        pieces[-1][1] = end
                    else:
                        pieces.append([start, end])
            out += [(c, start, c, end) if axis == 0 else (start, c, end, c) for start, end in pieces]
    return np.asarray(out, dtype=float).reshape(-1, 4)


# -- the page -------------------------------------------------------------------------------------------------------


_PAGE = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>@TITLE@</title>
<link rel="icon" href="data:,">
<style>
  html, body { margin: 0; height: 100%; font: 13px/1.4 system-ui, sans-serif; color: #222; background: #f4f4f2; }
  #app { display: grid; grid-template-columns: 1fr 380px; grid-template-rows: 1fr auto; height: 100vh; }
  #view { position: relative; overflow: hidden; background: #dfe3e8; }
  #view canvas { display: block; width: 100%; height: 100%; cursor: grab; }
  #labels { position: absolute; inset: 0; pointer-events: none; }
  .tag { position: absolute; transform: translate(-50%, -100%); white-space: nowrap; padding: 1px 4px;
         border-radius: 3px; background: rgba(255,255,255,.8); font-size: 11px; }
  .tag b { font-weight: 600; } .tag i { color: #555; }
  #panel { grid-row: 1 / span 2; grid-column: 2; overflow: auto; padding: 10px 12px; background: #fff;
           border-left: 1px solid #ccc; }
  #panel h1 { font-size: 16px; margin: 0 0 2px; } #panel h2 { font-size: 13px; margin: 12px 0 4px; }
  #meta { color: #666; }
  #graph { width: 100%; height: auto; border: 1px solid #e4e4e4; background: #fcfcfc; }
  #legend span { display: inline-block; margin: 0 10px 2px 0; }
  #legend i { display: inline-block; width: 14px; height: 3px; vertical-align: middle; margin-right: 4px; }
  #states { border-collapse: collapse; width: 100%; } #states td { padding: 1px 4px; border-top: 1px solid #eee; }
  #bar { grid-column: 1; display: flex; gap: 8px; align-items: center; padding: 6px 10px; background: #fff;
         border-top: 1px solid #ccc; }
  #timeline { flex: 1; } #clock { font-variant-numeric: tabular-nums; min-width: 9em; }
  #keys button { padding: 1px 5px; } #keys button.on { background: #2a5bd7; color: #fff; }
  #message { position: absolute; top: 40%; width: 100%; text-align: center; color: #a00; }
</style>
<script type="importmap">@IMPORTMAP@</script>
<script type="application/json" id="snippet-data">@DATA@</script>
</head>
<body>
<div id="app">
  <div id="view"><div id="labels"></div></div>
  <div id="panel">
    <h1 id="title"></h1>
    <div id="meta"></div>
    <h2 id="keyframe-title">keyframe</h2>
    <svg id="graph" viewBox="0 0 360 360" role="img" aria-label="keyframe graph"></svg>
    <div id="legend"></div>
    <h2>animation labels</h2>
    <table id="states"></table>
  </div>
  <div id="bar">
    <button id="play" type="button">play</button>
    <input id="timeline" type="range" min="0" step="0.01" value="0" list="keyframe-ticks" aria-label="time">
    <datalist id="keyframe-ticks"></datalist>
    <span id="clock"></span>
    <label title="playback rests on each keyframe anyway; this stops it there"><input id="stop" type="checkbox">
      stop at keyframes</label>
    <label><input id="show-tags" type="checkbox" checked> labels</label>
    <span id="keys"></span>
  </div>
</div>
<script type="module">
@VIEWER@
</script>
</body>
</html>
"""


def render_html(snippet: Snippet, spec, animation, *, three: Path | None = None, motions: dict | None = None) -> str:
    """The complete page for a snippet, its spec and its animation (``motions``: as :func:`viewer_data`)."""
    page = _page_data(snippet, spec, animation, motions)
    viewer = resources.files("app.export").joinpath("viewer.js").read_text(encoding="utf-8")
    if "outline" in page:  # a room of its own outline: the module that lays its floor
        viewer += "\n" + resources.files("app.export").joinpath("outline.js").read_text(encoding="utf-8")
    if "</script" in viewer.lower() or "<!--" in viewer:
        raise AssertionError("viewer.js must not contain '</script' or '<!--': it is inlined into a script element")
    title = f"{snippet.label} ({snippet.venue})".replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    # every '<' in the JSON is inside a string: \\u003c keeps the script element's content from ending early
    return (_PAGE.replace("@TITLE@", title)
            .replace("@IMPORTMAP@", json.dumps(three_import_map(three), separators=(",", ":")))
            .replace("@VIEWER@", viewer)
            .replace("@DATA@", _json(page).replace("<", "\\u003c")))


# -- the command ------------------------------------------------------------------------------------------------
