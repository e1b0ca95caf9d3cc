"""Real scenes (section 7.4): a room's measured instances and relations, the start of a mixed-reality snippet.

A scene file lists the real characters and objects of a room, each with its category and its measured
pose, and the relations between them (a person sitting on a chair, a cup on a table)::

    {
      "format": "activity-snippets/scene", "version": 1, "venue": "restaurant",
      "instances": [
        {"id": "table", "category": "table", "position": [0.0, 0.0, 0.0], "orientation": 0.0},
        {"id": "chair", "category": "chair", "position": [0.0, -0.7, 0.0], "orientation": 1.5708},
        {"id": "me", "category": "customer", "position": [0.0, -0.7, 0.0], "body": 1.5708, "head": 0.0}
      ],
      "relations": [
        {"source": "me", "target": "chair", "categories": ["sit on"]},
        {"source": "me", "target": "me", "categories": ["sitting"]}
      ]
    }

Poses are in the venue's room frame (metres, radians; the room is centred on the origin, ``room.size``
of the venue's spec); a character has ``body`` and ``head`` (relative to the body) yaws, an object an
``orientation``. The scene becomes a partial first keyframe description whose nodes and edges are all
``fixed`` (:meth:`Scene.partial_graph`): the generator adds virtual instances and relations around them,
and the solver keeps every real instance exactly where it was measured (:meth:`Scene.poses`).

Checked on reading, each problem reported with the entry it is in (``ROOM.json: $.instances[2] ('sofa'):
...``): the layout (JSON Schema), finite numbers, unique ids, categories the venue knows, relations between
listed instances in categories the venue allows between them, footprints inside the room, furniture and
characters on the floor (``z`` 0) and items not below it, attachments that hold at the measured poses (a
held item at its holder's hand, a sitter on its seat, an item on or in what carries it: within
:data:`ANCHOR_TOLERANCE` of where the venue's geometry puts it), and real instances that overlap at their
measured poses (their 3D colliders, the solver's own, more than 1 cm deep) — measurement errors the solver
could not repair, since it may not move real instances.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

import jsonschema
import numpy as np

from constraints.compiler import compile_constraints
from snippet.errors import DataError, UserError
from snippet.io import check_format, json_path, read_json, schema_error, schema_message
from snippet.model import CharacterPose, Edge, KeyframeDescription, Node, ObjectPose, Pose, local_point, world_point
from solver.pipeline import find_collisions, pin_rows
from solver.problem import Problem

FORMAT = "activity-snippets/scene"
VERSION = 1
ANCHOR_TOLERANCE = 0.15  # metres between a real child and where its real parent's anchor puts it (hand, seat)
SURFACE_TOLERANCE = 0.03  # metres off a top surface's footprint or height for an item resting on it


class SceneError(DataError):
    """A scene file that cannot be used: the message names the file and the entry."""


@cache
def _validator() -> jsonschema.Draft202012Validator:
    schema = json.loads(resources.files("snippet").joinpath("schemas/scene.schema.json").read_text())
    return jsonschema.Draft202012Validator(schema)


@dataclass(frozen=True)
class Scene:
    """A checked real scene: the file it came from, its venue, its instances with their poses, its relations."""

    path: str
    venue: str
    nodes: tuple[Node, ...]  # all fixed
    poses_by_id: dict[str, Pose]
    relations: tuple[Edge, ...]  # all fixed

    @property
    def ids(self) -> frozenset[str]:
        return frozenset(node.id for node in self.nodes)

    def partial_graph(self) -> KeyframeDescription:
        """The real scene graph as a partial G_0: every node and edge fixed (section 7.4)."""
        return KeyframeDescription(self.nodes, self.relations)

    def poses(self) -> dict[str, Pose]:
        """Measured pose per real instance, for the solver to keep."""
        return dict(self.poses_by_id)


def _where(path: str, parts, entry: dict | None = None) -> str:
    label = f" ({entry['id']!r})" if isinstance(entry, dict) and isinstance(entry.get("id"), str) else ""
    return f"{path}: {json_path(parts)}{label}"


def scene_from_dict(data, spec, path: str = "<scene>") -> Scene:
    """Validate plain data against the venue ``spec`` and build a :class:`Scene`; :class:`SceneError` if bad."""
    check_format(data, path, FORMAT, VERSION, SceneError)
    error = schema_error(_validator(), data)
    if error is not None:
        parts = list(error.absolute_path)
        entry = data.get(parts[0])[parts[1]] if len(parts) >= 2 and parts[0] in ("instances", "relations") else None
        raise SceneError(f"{_where(path, parts, entry)}: {schema_message(error, _validator().schema)}")
    if data["venue"] != spec.venue:
        raise SceneError(f"{path}: $.venue: the scene is a {data['venue']!r}, but the spec is of the {spec.venue!r}")

    hx, hy = spec.room_size[0] / 2, spec.room_size[1] / 2
    nodes: list[Node] = []
    poses: dict[str, Pose] = {}
    for i, entry in enumerate(data["instances"]):
        where = _where(path, ["instances", i], entry)
        node_id, name = entry["id"], entry["category"]
        if node_id in poses:
            raise SceneError(f"{where}: the id {node_id!r} is used by an earlier instance")
        category = spec.categories.get(name)
        if category is None:
            raise SceneError(f"{where}: unknown category {name!r}; the {spec.venue} knows: "
                             f"{', '.join(sorted(spec.categories))}")
        position = tuple(float(x) for x in entry["position"])
        for key in ("position", "orientation", "body", "head"):
            values = entry.get(key)
            if values is not None and not all(math.isfinite(v) for v in (values if key == "position" else [values])):
                raise SceneError(f"{where}: {key} must be finite numbers, not {values!r}")
        if category.is_character:
            if "orientation" in entry or "body" not in entry:
                raise SceneError(f"{where}: {name!r} is a character: give its \"body\" (and \"head\") yaw, "
                                 "not an \"orientation\"")
            pose: Pose = CharacterPose(position, float(entry["body"]), float(entry.get("head", 0.0)))
        else:
            if "body" in entry or "head" in entry or "orientation" not in entry:
                raise SceneError(f"{where}: {name!r} is an object: give its \"orientation\", not \"body\"/\"head\"")
            pose = ObjectPose(position, float(entry["orientation"]))
        x, y, z = position
        if spec.room.shaped:  # a room of its own outline: on its floor, every footprint corner within 1 cm of it
            if not spec.room.contains((x, y)):
                raise SceneError(f"{where}: position ({x:g}, {y:g}) is outside the room's outline")
            if any(spec.room.depth(corner) < -0.01 for corner in _footprint_corners(category, pose)):
                raise SceneError(f"{where}: its footprint reaches outside the room's outline")
        if not spec.room.shaped and not (-hx <= x <= hx and -hy <= y <= hy):
            raise SceneError(f"{where}: position ({x:g}, {y:g}) is outside the room, which spans "
                             f"[{-hx:g}, {hx:g}] x [{-hy:g}, {hy:g}] m")
        corners = _footprint_corners(category, pose)
        if not spec.room.shaped and any(abs(cx) > hx + 0.01 or abs(cy) > hy + 0.01 for cx, cy in corners):
            raise SceneError(f"{where}: its footprint reaches outside the room, which spans "
                             f"[{-hx:g}, {hx:g}] x [{-hy:g}, {hy:g}] m")
        if category.kind != "item" and abs(z) > 1e-6:
            raise SceneError(f"{where}: a {category.kind} stands on the floor: its z must be 0, not {z:g} (a sitter's "
                             "height comes from its seat)")
        if z < 0:
            raise SceneError(f"{where}: z {z:g} is below the floor")
        nodes.append(Node(node_id, name, True))
        poses[node_id] = pose

    category_of = {node.id: node.category for node in nodes}
    merged: dict[tuple[str, str], set[str]] = {}
    for j, entry in enumerate(data.get("relations", [])):
        where = f"{path}: {json_path(['relations', j])} ({entry['source']!r} -> {entry['target']!r})"
        for end in ("source", "target"):
            if entry[end] not in poses:
                raise SceneError(f"{where}: {entry[end]!r} is not one of the scene's instances")
        u, v = spec.categories[category_of[entry["source"]]], spec.categories[category_of[entry["target"]]]
        for c in entry["categories"]:
            edge = spec.edges.get(c)
            if edge is None:
                raise SceneError(f"{where}: unknown relation {c!r}; the {spec.venue} knows: "
                                 f"{', '.join(sorted(spec.edges))}")
            if edge.is_self != (entry["source"] == entry["target"]):
                what = "a status: its source and target are one instance" if edge.is_self else \
                    "an interaction between two instances"
                raise SceneError(f"{where}: {c!r} is {what}")
            if not edge.is_self and not spec.may_connect(edge, u, v):
                raise SceneError(f"{where}: the {spec.venue} does not allow {c!r} from a {u.name} to a {v.name}")
        merged.setdefault((entry["source"], entry["target"]), set()).update(entry["categories"])
    relations = tuple(Edge(s, t, frozenset(c), True) for (s, t), c in merged.items())
    scene = Scene(path, spec.venue, tuple(nodes), poses, relations)
    _check_overlaps(scene, spec, data)
    return scene


def _footprint_corners(category, pose: Pose) -> list[tuple[float, float]]:
    """World points of a posed footprint's outline (a circle by eight points on it)."""
    footprint = category.footprint
    if footprint.shape == "circle":
        r, (ox, oy) = footprint.radius, footprint.offset
        local = [(ox + r * math.cos(a), oy + r * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 8, endpoint=False)]
    else:
        local = list(footprint.polygon())
    return [world_point(pose, lx, ly) for lx, ly in local]


def _check_attachments(scene: Scene, spec, compiled, data: dict) -> None:
    """Each real attachment must hold where its child and parent were measured (section 6.1.3's hard links
    are not solved for real instances: both stay put)."""
    index = [n.id for n in scene.nodes]
    poses = scene.poses()
    for a in compiled.attachments:
        child, parent = poses[a.child], poses[a.parent]
        pc = spec.categories[scene.partial_graph().node(a.parent).category]
        cx, cy, cz = child.position
        pz = parent.position[2]
        lx, ly = local_point(parent, cx, cy)  # the child in the parent's frame
        problem = None
        if a.anchor in ("hand", "seat"):  # the nearest of the parent's hands or seats
            anchors = (pc.hands or (pc.hand,)) if a.anchor == "hand" else (pc.seats or (pc.seat,))
            gaps = [math.hypot(lx - p.offset[0], ly - p.offset[1]) for p in anchors]
            if a.anchor == "hand":
                gaps = [math.hypot(g, cz - pz - p.height) for g, p in zip(gaps, anchors, strict=True)]
            gap = min(gaps)
            if gap > ANCHOR_TOLERANCE:
                nearest = "nearest " if len(anchors) > 1 else ""
                problem = f"is {gap:.2f} m from the {nearest}{a.anchor} of {a.parent!r} ({a.edge!r})"
        elif a.anchor == "top":  # the top the link names, else the one at the child's height (a desk's lower top)
            top = pc.tops[a.top] if a.top else min(pc.tops.values(), key=lambda s: abs(cz - pz - s.height))
            fp = top.footprint
            if fp.shape == "circle":
                off = max(math.hypot(lx - fp.offset[0], ly - fp.offset[1]) - fp.radius, 0.0)
            else:
                poly = np.asarray(fp.polygon())
                lo, hi = poly.min(0), poly.max(0)
                off = math.hypot(max(lo[0] - lx, 0, lx - hi[0]), max(lo[1] - ly, 0, ly - hi[1]))
            height = abs(cz - pz - top.height)
            if off > SURFACE_TOLERANCE or height > SURFACE_TOLERANCE:
                problem = (f"is not on the top of {a.parent!r} ({a.edge!r}): {off:.2f} m off its surface and "
                           f"{height:.2f} m off its height {pz + top.height:g} m")
        else:  # inside an item (a soup in a dish): at its position
            gap = math.hypot(lx, ly)
            if gap > pc.radius or abs(cz - pz) > SURFACE_TOLERANCE + 0.05:
                problem = f"is not at {a.parent!r} ({a.edge!r}): {gap:.2f} m away"
        if problem is not None:
            i = index.index(a.child)
            raise SceneError(f"{_where(scene.path, ['instances', i], data['instances'][i])}: {problem} at the "
                             "measured poses")


def _check_overlaps(scene: Scene, spec, data: dict) -> None:
    """Real instances must not overlap where they were measured (the solver's colliders, all pinned)."""
    if not scene.nodes:
        return
    frame = scene.partial_graph()
    try:
        compiled = compile_constraints(spec, [frame])
    except UserError as error:
        raise SceneError(f"{scene.path}: the real scene does not fit the {spec.venue} spec: {error}") from None
    _check_attachments(scene, spec, compiled, data)
    problem = Problem(compiled, pinned=pin_rows(compiled, scene.poses()))
    state = problem.decode(problem.lower[None])[0]  # every variable pinned: the parameters are empty
    collisions = find_collisions(problem, state)
    if collisions:
        worst = max(collisions, key=lambda c: c.depth)
        index = [n.id for n in scene.nodes]
        i = max(index.index(worst.a), index.index(worst.b))
        other = worst.a if index[i] == worst.b else worst.b
        raise SceneError(f"{_where(scene.path, ['instances', i], data['instances'][i])}: overlaps {other!r} by "
                         f"{worst.depth * 100:.1f} cm at the measured poses; real instances cannot be moved")


def read_scene(path: str | Path, spec) -> Scene:
    """Read and check a scene file for the venue ``spec``."""
    return scene_from_dict(read_json(path, SceneError), spec, str(path))


def attaching_categories(spec) -> frozenset[str]:
    """Edge categories whose *target* rides on the source (``hold``: an attachment template with parent ``u``):
    the generator may not add them to a real target, which must stay where it was measured."""
    return frozenset(name for name, edge in spec.edges.items()
                     if any(t.kind == "attachment" and t.parent == "u" for t in edge.templates))


def locks_for(scene: Scene | None, spec, extra=()):
    """The generator's :class:`~generator.sampling.Locks` for a scene's real instances (and ``extra`` ids)."""
    from generator.sampling import Locks  # torch: loaded when something samples

    ids = frozenset(extra) | (scene.ids if scene is not None else frozenset())
    return Locks(ids, attaching_categories(spec))
