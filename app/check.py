"""An independent plausibility check of an instantiated snippet: what a person would see is wrong.

``check_snippet(snippet, spec)`` measures the solver's output the way a viewer sees it and returns a
:class:`Verdict`: every failure with the keyframe (1-based, as the pictures are numbered) or the
animation time, the instances, its kind and its size in metres. ``format_verdict`` prints it for the
terminal; :meth:`Verdict.to_dict` is for ``report.json``.

The check shares no code with the cost closures: it imports nothing of ``constraints/`` or
``solver/``. It reads the spec's declared data (footprints, height bands, tops, anchors, the attachment
templates of its edge categories) and does its own geometry with shapely.

What it measures, per keyframe:

* **Bodies.** Every instance is the stack of its category's height bands, each band its footprint
  posed at the instance's pose (x, y, yaw) and spanning ``z + from`` to ``z + to``, ``z`` the pose's base
  height as written (0 for the floor; the top of the furniture an item rests on; hand height for a held
  item). A sitter's frame stays at its seat's base, as the solver writes it: its bands start on the
  floor and its legs go under a table top. A character lying on a bed (the child of a ``lie`` link) is its
  lying body instead, as the spec declares it (``lying``: a box ``length`` by ``width`` centred on its
  position, from its base, the mattress, up by ``depth``).
* **collision.** For every pair of instances with bands whose height ranges overlap by more than 1 mm,
  the *penetration depth*: the length of the shortest horizontal translation that separates the two
  posed band footprints (the minimum translation distance, the distance from the origin to the
  boundary of their Minkowski difference), the largest over the pair's band pairs. It is exact for
  circles and convex polygons (every shipped footprint); a non-convex polygon is cut into triangles and
  the depth is the largest over the pieces, a lower bound. Only the direct attachment pair is exempt
  (a sitter and its seat, a holder and the held item, an item and the top it rests on or in, but not a
  lying character and its bed: it lies on the mattress, which it only touches, and clear of a headboard; an item
  worn at its wearer's position shares the wearer's exemptions), and what the spec lets share a place
  (items in one container whose top ``shares``, items of a category that ``stacks`` in one hand). Two
  plates on one table or two people at one table are not exempt.
* **Support.** An item ``above`` a top, or in a container's top (``anchor: top`` in the spec: a furniture's
  top, or an item's, a glass on a tray), must have its base at the top's height (else **unsupported**, by
  the vertical gap), its centre on the top (else **unsupported**: it would fall) and its footprint wholly on
  it (else **overhang**, by the largest distance from a point of its footprint to the top's polygon); on the
  top its link names (``top: shelf``), else on one of the parent's tops. An item on or in another *item*
  (``anchor: position``: soup in a dish) rests on the parent's top, at the parent's base plus the parent's
  height, within the parent's footprint. An item on the floor by an edge (``anchor: floor``) has its base at
  0 (else **unsupported**) and its footprint in the room (else **overhang**); one ``under`` a furniture
  (``anchor: under``) has its base on the floor the furniture stands on and its footprint within the
  furniture's (else **overhang**), and neither is exempt from colliding with its parent: a bag under a table
  collides with its legs, and with its top if it is too tall. A loose item (nobody holds it, no edge places
  it) must rest on some top, a furniture's or an item's (food on a plate), or on the floor where the spec's
  surface rules name the floor for it; on the floor it is **unsupported** where they do not and the spec
  gives it a surface to rest on that is in the keyframe.
* **off-seat / off-hand / off-anchor.** A sitter at a seat anchor of its seat (the nearest of its
  ``seats``: the seat's planar point, at the seat's base height), a held item at one of its holder's hand anchors,
  a worn item at its wearer's position: the 3D distance from where it should be. A lying character
  (**off-anchor**, **overhang**): its body's centre at its bed's place to lie (``lie``: the point, at the
  mattress), its head at the head end (how far its head is from where it would be were it turned along the bed
  as ``lie.head`` says), all of its lying body on the bed's footprint.
* **out-of-room.** Every band footprint inside the spec's room: its rectangle, or the polygon of its ``outline``
  (an L, a room with a notch): how far it reaches outside.
* **description.** Statuses and attachments that contradict each other, by the spec's description rules
  (:mod:`dsl.descriptions`: a sitter has a seat, two hands at most, held or on one thing, ...), and a top
  with a ``capacity`` that holds more: the children whose links name it (or mean it: a parent's only top)
  and the items that lie on it without such a link (loose, or free on a parent with several tops). An item on
  or in a top with a ``headroom`` that is taller than that is a **collision** with what is above the top (a
  shelf, a lid), by how far it reaches into it.

Over the animation (every sample of ``app.animation.animate`` between keyframes; the keyframes themselves are
checked above): **walker-clearance**, the torso circles of a walking character (labelled ``walking``, or moving at
all: a turn in place is judged as a step) and any other character must not overlap (clearance = centre distance −
r_a − r_b ≥ 0; the failure's depth is the overlap), and **walker-collision**, a walking character's bands against
furniture bands (the penetration depth above; its own seat of either end of the walk is exempt). A character lying
in bed at a sample is its lying body there: a walker keeps clear of it as of furniture. One failure per pair and
transition, at its worst sample, and only where the walk is worse than the two keyframes it joins.

A failure is reported when its size exceeds ``tolerance`` (1 cm); a description failure always is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np
import shapely
from shapely.geometry import MultiPoint, Point, Polygon
from shapely.geometry import box as shapely_box

from app.animation import Animation, animate
from dsl.descriptions import CAPACITY, HEADROOM, Link, attachments, over_capacity, too_tall, violations
from dsl.geometry import Footprint
from dsl.spec import Category, Spec
from snippet.errors import UserError
from snippet.model import CHARACTER, CharacterPose, KeyframeDescription, Snippet

__all__ = ["KINDS", "Failure", "Shape", "Verdict", "check_snippet", "format_verdict", "penetration_depth",
           "pose_footprint"]

# every kind of failure, in the order counts and equal-sized failures are listed
KINDS = ("description", "out-of-room", "collision", "unsupported", "overhang", "off-seat", "off-hand",
         "off-anchor", "walker-clearance", "walker-collision")
VERTICAL_CONTACT = 1e-3  # bands meeting over less height than this (a plate on a table top) only touch
CIRCLE_SEGMENTS = 16  # shapely quad_segs: circles as 64-gons where a polygon is needed (error < 0.02 %)


# -- the verdict ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Failure:
    """One thing wrong: its kind, the instances, the size in metres (None for a description failure) and
    where: ``keyframe`` (1-based) or ``time`` (seconds into the animation)."""

    kind: str
    instances: tuple[str, ...]
    depth: float | None
    keyframe: int | None = None
    time: float | None = None
    detail: str = ""

    @property
    def where(self) -> str:
        return f"keyframe {self.keyframe}" if self.keyframe is not None else f"t = {self.time:.2f} s"

    def to_dict(self) -> dict:
        return {"kind": self.kind, "instances": list(self.instances),
                "depth": None if self.depth is None else round(float(self.depth), 6),
                "keyframe": self.keyframe, "time": None if self.time is None else round(float(self.time), 6),
                "detail": self.detail}


def _order(failure: Failure) -> tuple:
    return (failure.keyframe if failure.keyframe is not None else math.inf,
            failure.time if failure.time is not None else -1.0, KINDS.index(failure.kind), failure.instances,
            -(failure.depth or 0.0), failure.detail)


def _severity(failure: Failure) -> tuple:
    """Worst first: description failures, then by size, then in the verdict's order."""
    return (-(math.inf if failure.depth is None else failure.depth), _order(failure))


@dataclass(frozen=True)
class Verdict:
    """Everything wrong with a snippet, in a deterministic order (by keyframe, then animation time, kind,
    instances)."""

    failures: tuple[Failure, ...]
    tolerance: float
    keyframes: int
    samples: int = 0  # animation samples between keyframes that were checked

    @property
    def passed(self) -> bool:
        return not self.failures

    @property
    def counts(self) -> dict[str, int]:
        """Failures per kind, every kind listed."""
        counts = dict.fromkeys(KINDS, 0)
        for failure in self.failures:
            counts[failure.kind] += 1
        return counts

    def worst(self, n: int | None = None) -> list[Failure]:
        ranked = sorted(self.failures, key=_severity)
        return ranked if n is None else ranked[:n]

    def to_dict(self) -> dict:
        return {"passed": self.passed, "tolerance": self.tolerance, "keyframes": self.keyframes,
                "samples": self.samples, "counts": self.counts,
                "failures": [f.to_dict() for f in self.failures]}


def format_verdict(verdict: Verdict, limit: int = 20) -> str:
    """The verdict for the terminal: a summary line, then one line per failure, worst first (description
    failures, then by size), at most ``limit`` lines and "… and N more" failures.

    A failure repeated unchanged (the same kind, instances, size and detail) over consecutive keyframes
    is one line naming the keyframes: ``keyframes 3–7``.

    >>> from dataclasses import replace
    >>> sitting = Failure("description", ("customer-3",), None, keyframe=1, detail="sitting on nothing")
    >>> v = Verdict((sitting, Failure("collision", ("plate-1", "plate-2"), 0.104, keyframe=2, detail="band0 / band0"),
    ...              replace(sitting, keyframe=2), replace(sitting, keyframe=3)), 0.01, 3)
    >>> print(format_verdict(v, limit=1))
    plausibility: 4 failures in 3 keyframes (description 3, collision 1)
      keyframes 1–3  description  customer-3: sitting on nothing
      … and 1 more
    """
    counts = ", ".join(f"{kind} {n}" for kind, n in verdict.counts.items() if n)
    span = f"{verdict.keyframes} keyframe{'s' if verdict.keyframes != 1 else ''}"
    if verdict.samples:
        span += f" and {verdict.samples} animation samples"
    if verdict.passed:
        return f"plausibility: passed ({span}, tolerance {verdict.tolerance * 100:g} cm)"
    lines = [f"plausibility: {len(verdict.failures)} failure{'s' if len(verdict.failures) != 1 else ''} in "
             f"{span} ({counts})"]
    runs: list[list[Failure]] = []
    open_runs: dict[tuple, list[Failure]] = {}
    for failure in sorted(verdict.failures, key=_order):
        if failure.keyframe is None:
            runs.append([failure])
            continue
        key = (failure.kind, failure.instances, failure.detail,
               None if failure.depth is None else round(failure.depth, 3))
        run = open_runs.get(key)
        if run is not None and run[-1].keyframe == failure.keyframe - 1:
            run.append(failure)
        else:
            open_runs[key] = run = [failure]
            runs.append(run)
    runs.sort(key=lambda run: _severity(max(run, key=lambda f: -1 if f.depth is None else f.depth)))
    shown = 0
    for run in runs[:limit]:
        first = run[0]
        where = first.where if len(run) == 1 else f"keyframes {first.keyframe}–{run[-1].keyframe}"
        size = "" if first.depth is None else f" {max(f.depth for f in run) * 100:.1f} cm"
        text = f"  {where}  {first.kind}{size}  {' / '.join(first.instances)}"
        lines.append(f"{text}: {first.detail}" if first.detail else text)
        shown += len(run)
    if shown < len(verdict.failures):
        lines.append(f"  … and {len(verdict.failures) - shown} more")
    return "\n".join(lines)


# -- posed shapes ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Shape:
    """A footprint posed in the world over a height range: a circle (``radius`` set) or a polygon.

    ``polygon`` is always there (a circle as a 64-gon) for containment and distances; ``pieces`` are the
    convex parts of a polygon's world vertices; ``reach`` bounds the shape around ``centre``.
    """

    centre: tuple[float, float]
    radius: float | None
    polygon: Polygon
    pieces: tuple[np.ndarray, ...] = ()
    reach: float = 0.0
    low: float = 0.0
    high: float = 0.0
    name: str = ""


@cache
def _local_pieces(footprint: Footprint) -> tuple[np.ndarray, ...]:
    """Convex parts of a polygon footprint in its local frame: itself when convex, else triangles."""
    vertices = np.asarray(footprint.polygon(), dtype=float)
    polygon = Polygon(vertices)
    if polygon.convex_hull.area - polygon.area <= 1e-12 * max(polygon.area, 1.0):
        return (vertices,)
    triangles = shapely.constrained_delaunay_triangles(polygon)
    return tuple(np.asarray(t.exterior.coords[:-1], dtype=float) for t in triangles.geoms)


def pose_footprint(footprint: Footprint, x: float, y: float, yaw: float, low: float = 0.0, high: float = 0.0,
                   name: str = "") -> Shape:
    """A footprint (local frame: +x forward, offset included) posed at ``(x, y)`` turned by ``yaw``.

    >>> from dsl.geometry import Footprint
    >>> s = pose_footprint(Footprint("box", size=(2.0, 1.0)), 1.0, 0.0, math.pi / 2)
    >>> [tuple(round(float(c), 6) + 0.0 for c in p) for p in s.pieces[0]]
    [(1.5, 1.0), (0.5, 1.0), (0.5, -1.0), (1.5, -1.0)]
    >>> knees = Footprint("circle", radius=0.2, offset=(0.1, 0.0))
    >>> [round(c, 6) + 0.0 for c in pose_footprint(knees, 0.0, 0.0, math.pi).centre]
    [-0.1, 0.0]
    """
    c, s = math.cos(yaw), math.sin(yaw)
    if footprint.shape == "circle":
        ox, oy = footprint.offset
        centre = (x + c * ox - s * oy + 0.0, y + s * ox + c * oy + 0.0)
        polygon = Point(centre).buffer(footprint.radius, quad_segs=CIRCLE_SEGMENTS)
        return Shape(centre, footprint.radius, polygon, (), footprint.radius, low, high, name)
    rotation = np.array([[c, -s], [s, c]])
    pieces = tuple(p @ rotation.T + (x, y) for p in _local_pieces(footprint))
    vertices = np.asarray(footprint.polygon(), dtype=float) @ rotation.T + (x, y)
    polygon = Polygon(vertices)
    centre = (float(vertices[:, 0].mean()), float(vertices[:, 1].mean()))
    reach = float(np.hypot(vertices[:, 0] - centre[0], vertices[:, 1] - centre[1]).max())
    return Shape(centre, None, polygon, pieces, reach, low, high, name)


def _circle_into_convex(centre, radius: float, vertices: np.ndarray) -> float:
    """Depth of a circle in a convex polygon: r − the centre's signed distance (negative inside)."""
    piece = Polygon(vertices)
    point = Point(centre)
    inside = bool(shapely.contains_xy(piece, *centre))
    signed = -piece.exterior.distance(point) if inside else piece.distance(point)
    return max(radius - signed, 0.0)


def _convex_mtd(a: np.ndarray, b: np.ndarray) -> float:
    """Minimum translation distance of two convex polygons: the origin's distance to the boundary of
    their Minkowski difference (the hull of the vertex differences), 0 when the origin is outside it."""
    hull = MultiPoint((a[:, None, :] - b[None, :, :]).reshape(-1, 2)).convex_hull
    if hull.geom_type != "Polygon" or not shapely.contains_xy(hull, 0.0, 0.0):
        return 0.0
    return float(hull.exterior.distance(Point(0.0, 0.0)))


def penetration_depth(a: Shape, b: Shape) -> float:
    """The length of the shortest horizontal translation that separates two posed footprints (0 when
    they do not overlap). Exact for circles and convex polygons; a lower bound for non-convex ones.

    >>> from dsl.geometry import Footprint
    >>> plate = Footprint("circle", radius=0.13)
    >>> round(penetration_depth(pose_footprint(plate, 0, 0, 0), pose_footprint(plate, 0.16, 0, 0)), 6)
    0.1
    >>> table = Footprint("box", size=(0.8, 1.2))
    >>> torso = Footprint("circle", radius=0.2)
    >>> round(penetration_depth(pose_footprint(table, 0, 0, 0), pose_footprint(torso, 0.5, 0, 0)), 6)
    0.1
    >>> square = Footprint("box", size=(1.0, 1.0))
    >>> round(penetration_depth(pose_footprint(square, 0, 0, 0), pose_footprint(square, 0.7, 0.2, 0)), 6)
    0.3
    """
    if math.hypot(a.centre[0] - b.centre[0], a.centre[1] - b.centre[1]) >= a.reach + b.reach:
        return 0.0
    if a.radius is not None and b.radius is not None:
        return max(a.radius + b.radius - math.hypot(a.centre[0] - b.centre[0], a.centre[1] - b.centre[1]), 0.0)
    if a.radius is not None or b.radius is not None:
        circle, polygon = (a, b) if a.radius is not None else (b, a)
        return max(_circle_into_convex(circle.centre, circle.radius, p) for p in polygon.pieces)
    return max(_convex_mtd(p, q) for p in a.pieces for q in b.pieces)


def _outside(polygon: Polygon, region: Polygon) -> float:
    """How far ``polygon`` reaches outside ``region``: the largest distance from a vertex of the part of
    ``polygon`` outside ``region`` to ``region`` (exact for a convex region). Against a region that is not
    convex (an L-shaped room) that part may touch the region at every vertex, a sliver cut off by an inward
    corner: its edges are measured too, every 5 mm."""
    if region.covers(polygon):
        return 0.0
    rest = polygon.difference(region)
    if region.convex_hull.area - region.area > 1e-9:
        rest = shapely.segmentize(rest, 0.005)
    points = shapely.get_coordinates(rest)
    if len(points) == 0:
        return 0.0
    return float(shapely.distance(region, shapely.points(points)).max())


def _pose(pose) -> tuple[float, float, float, float]:
    yaw = pose.body if isinstance(pose, CharacterPose) else pose.orientation
    return float(pose.position[0]), float(pose.position[1]), float(pose.position[2]), float(yaw)


def _bands(category: Category, pose) -> list[Shape]:
    x, y, z, yaw = _pose(pose)
    return [pose_footprint(b.footprint, x, y, yaw, z + b.low, z + b.high, b.name) for b in category.bands]


def _anchor_point(anchor, pose) -> np.ndarray:
    x, y, z, yaw = _pose(pose)
    ox, oy = anchor.offset if anchor is not None else (0.0, 0.0)
    height = anchor.height if anchor is not None else 0.0
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([x + c * ox - s * oy, y + s * ox + c * oy, z + height])


def _reach(category: Category) -> float:
    """Radius around the instance's position that holds every band."""
    out = category.radius
    for band in category.bands:
        fp = band.footprint
        if fp.shape == "circle":
            out = max(out, math.hypot(*fp.offset) + fp.radius)
        else:
            out = max(out, max(math.hypot(px, py) for px, py in fp.polygon()))
    return out


def _collision(a: list[Shape], b: list[Shape]) -> tuple[float, Shape | None, Shape | None, float]:
    """The deepest penetration between two band stacks: (depth, band of a, band of b, height overlap)."""
    best = (0.0, None, None, 0.0)
    for sa in a:
        for sb in b:
            overlap = min(sa.high, sb.high) - max(sa.low, sb.low)
            if overlap <= VERTICAL_CONTACT:
                continue
            depth = penetration_depth(sa, sb)
            if depth > best[0]:
                best = (depth, sa, sb, overlap)
    return best


# -- attachments as the spec declares them -------------------------------------------------------------------


# -- the check --------------------------------------------------------------------------------------------------


def check_snippet(snippet: Snippet, spec: Spec, animation: Animation | None = None, *, tolerance: float = 0.01,
                  walks: bool = True) -> Verdict:
    """Check an instantiated snippet as a viewer sees it (see the module's docstring for each measure).

    Parameters
    ----------
    snippet : Snippet
        An instantiated snippet (with ``poses``) of the spec's venue.
    spec : Spec
        The venue spec: its declared geometry and attachment templates are what the poses are held to.
    animation : Animation, optional
        The snippet's animation; ``app.animation.animate(snippet, spec)`` when not given.
    tolerance : float
        Metres a measure may be off before it is a failure (a description failure always is one).
    walks : bool
        False checks the keyframes only (no animation is made or read).

    Returns
    -------
    Verdict
        The failures over the tolerance, in keyframe, time, kind and instance order.

    Raises
    ------
    UserError
        The snippet has no poses, or does not fit the spec (another venue, an unknown category, a
        node without a pose).

    Examples
    --------
    Two plates on a table, 16 cm apart centre to centre (each 13 cm in radius), and a customer
    ``sitting`` with no seat:

    >>> from dsl.spec import load_spec
    >>> from snippet.model import CharacterPose, ObjectPose
    >>> from snippet.resources import shipped_spec
    >>> spec = load_spec(shipped_spec("restaurant"))
    >>> frame = KeyframeDescription.build(
    ...     [("table", "table"), ("plate-1", "plate"), ("plate-2", "plate"), ("ann", "customer")],
    ...     [("plate-1", "table", "above"), ("plate-2", "table", "above"), ("ann", "ann", "sitting")])
    >>> poses = {"table": ObjectPose((0.0, 0.0, 0.0), 0.0), "plate-1": ObjectPose((-0.08, 0.0, 0.75), 0.0),
    ...          "plate-2": ObjectPose((0.08, 0.0, 0.75), 0.0), "ann": CharacterPose((0.0, 1.2, 0.0), -1.5708)}
    >>> verdict = check_snippet(Snippet("demo", "restaurant", (frame,), (poses,)), spec)
    >>> verdict.passed, verdict.counts["collision"], verdict.counts["description"]
    (False, 1, 1)
    >>> print(format_verdict(verdict))
    plausibility: 2 failures in 1 keyframe (description 1, collision 1)
      keyframe 1  description  ann: sitting needs a seat: is sitting but the child of no 'sit on' link (at least 1)
      keyframe 1  collision 10.0 cm  plate-1 / plate-2: band0 of plate-1 into band0 of plate-2 (0.030 m of height ...)
    """
    if snippet.poses is None:
        raise UserError("the snippet has no poses: instantiate it before checking it")
    if snippet.venue != spec.venue:
        raise UserError(f"the snippet is for venue {snippet.venue!r}, the spec ({spec.path}) for {spec.venue!r}")
    failures: list[Failure] = []
    for k in range(len(snippet.keyframes)):
        failures.extend(_check_keyframe(snippet, spec, k, tolerance))
    samples = 0
    if walks and len(snippet.keyframes) > 1:
        if animation is None:
            animation = animate(snippet, spec)
        walk_failures, samples = _check_walks(snippet, spec, animation, tolerance)
        failures.extend(walk_failures)
    return Verdict(tuple(sorted(failures, key=_order)), tolerance, len(snippet.keyframes), samples)


def _category(spec: Spec, frame: KeyframeDescription, node_id: str, k: int) -> Category:
    name = frame.node(node_id).category
    if name not in spec.categories:
        raise UserError(f"$.keyframes[{k}]: node {node_id!r}: unknown category {name!r} in venue {spec.venue!r}")
    return spec.categories[name]


def _check_keyframe(snippet: Snippet, spec: Spec, k: int, tolerance: float) -> list[Failure]:
    frame = snippet.keyframes[k]
    poses = snippet.poses[k]
    number = k + 1
    ids = [n.id for n in frame.nodes]
    missing = [i for i in ids if i not in poses]
    if missing:
        raise UserError(f"$.poses[{k}]: no pose for {', '.join(missing)} (every node of a keyframe needs one)")
    cats = {i: _category(spec, frame, i, k) for i in ids}
    links = attachments(spec, snippet.keyframes, k)
    # characters a `lie` link lays on a bed: their bodies are their lying bodies
    lying = {link.child for link in links if link.anchor == "lie" and cats[link.child].lying is not None}
    out: list[Failure] = []

    def fail(kind, instances, depth, detail):
        out.append(Failure(kind, tuple(instances), None if depth is None else float(depth), keyframe=number,
                           detail=detail))

    # description rules: the spec's, as the compiler applies them to what it compiles (a top's capacity is counted
    # below, with the items that lie on it with no link that names it)
    for broken in violations(spec, frame, links, k):
        if broken.top is None:
            fail("description", [broken.node, *sorted(broken.partners)], None, f"{broken.rule.name}: {broken.reason}")

    shapes = {i: _lying_bands(cats[i], poses[i]) if i in lying else _bands(cats[i], poses[i]) for i in ids}

    # the room
    hx, hy = spec.room_size[0] / 2, spec.room_size[1] / 2
    room = Polygon(spec.room.outline()) if spec.room.shaped else shapely_box(-hx, -hy, hx, hy)
    named = (f"the {spec.room_size[0]:g} × {spec.room_size[1]:g} m room" if not spec.room.shaped
             else f"the room's outline ({len(spec.room.outline())} corners)")
    for node_id in ids:
        worst = max((_outside(s.polygon, room), s.name) for s in shapes[node_id])
        if worst[0] > tolerance:
            fail("out-of-room", [node_id], worst[0], f"its {worst[1]} reaches {worst[0]:.3f} m outside {named}")

    # attachments: where each child should be
    exempt: set[frozenset[str]] = set()
    parent_of: dict[str, Link] = {}
    on_top: dict[tuple[str, str], list[str]] = {}  # (owner, top name) -> what lies on or in that top
    for link in links:
        parent_of.setdefault(link.child, link)
        child, parent = link.child, link.parent
        cc, pc = cats[child], cats[parent]
        if link.anchor in ("floor", "under"):  # on the floor, by or under its parent: it collides with it
            failure = _on_floor(cc, poses[child], parent, pc, poses[parent], link.anchor, room, tolerance)
            if failure is not None:
                fail(failure[0], [child, parent], failure[1], f"{failure[2]} ({link.edge})")
            continue
        if link.anchor == "lie":  # on the bed's mattress, along it, the head at its head end; not exempt from it
            if child in lying and pc.lie is not None:
                for kind, depth, detail in _lies(cc, poses[child], parent, pc, poses[parent], tolerance):
                    fail(kind, [child, parent], depth, f"{detail} ({link.edge})")
            continue
        exempt.add(frozenset((link.child, link.parent)))
        here = np.array(poses[child].position, dtype=float)
        if link.anchor in ("seat", "hand") or (link.anchor == "position" and pc.kind != "item"):
            if link.anchor == "seat":  # whichever of the parent's seats is nearest (a sofa for three)
                seats = [_anchor_point(seat, poses[parent]) for seat in (pc.seats or (pc.seat,))]
                for seat in seats:
                    seat[2] = poses[parent].position[2]  # a sitter's frame stays at its seat's base
                target = min(seats, key=lambda point: float(np.linalg.norm(here - point)))
                kind, what = "off-seat", f"the {'nearest ' if len(seats) > 1 else ''}seat of {parent}"
            elif link.anchor == "hand":  # whichever of the holder's hands is nearest
                hands = [_anchor_point(hand, poses[parent]) for hand in (pc.hands or (pc.hand,))]
                target = min(hands, key=lambda point: float(np.linalg.norm(here - point)))
                kind, what = "off-hand", f"the nearest hand of {parent}"
            else:
                target = np.array(poses[parent].position, dtype=float)
                kind, what = "off-anchor", f"the position of {parent}"
            distance = float(np.linalg.norm(here - target))
            if distance > tolerance:
                fail(kind, [child, parent], distance, f"{distance:.3f} m from {what} ({link.edge})")
            continue
        if cc.kind == "character":
            continue  # a character on a top: not something the shipped specs declare
        # an item on (or in) a top (a furniture's or an item's: the one its link names, if it names one), or on
        # another item (anchor: position, a soup in a dish)
        if link.anchor == "position":
            px, py, pz, pyaw = _pose(poses[parent])
            tops = [(pose_footprint(pc.footprint, px, py, pyaw).polygon, pz + pc.height, f"the top of {parent}", None)]
        else:
            tops = [top for top in _tops(pc, poses[parent], parent) if link.top in (None, top[3])]
            if tops:
                name = link.top or _resting_on(cc, poses[child], tops)[3]
                on_top.setdefault((parent, name), []).append(child)
        failure = _support(child, cc, poses[child], tops, tolerance)
        if failure is not None:
            kind, depth, detail = failure
            fail(kind, [child, parent], depth, f"{detail} ({link.edge})")

    # worn items (attached at a character's position) share their wearer's exemptions
    worn = {link.child: link.parent for link in links if link.anchor == "position" and cats[link.parent].kind != "item"}

    # loose items: on some top (a furniture's, or an item's: food on a plate), or on the floor where the venue has
    # nowhere for them
    for node_id in ids:
        category = cats[node_id]
        if category.kind != "item" or node_id in parent_of:
            continue
        x, y, z, _ = _pose(poses[node_id])
        candidates = []
        for other in ids:
            if other != node_id and cats[other].kind in ("furniture", "item"):  # an item without tops gives none
                for polygon, height, name, top in _tops(cats[other], poses[other], other):
                    candidates.append((other, polygon, height, name, top))
        resting = [c for c in candidates if abs(z - c[2]) <= tolerance and shapely.intersects_xy(c[1], x, y)]
        if resting:
            footprint = pose_footprint(category.footprint, x, y, _pose(poses[node_id])[3]).polygon
            chosen = min(resting, key=lambda c: (_outside(footprint, c[1]), c[0]))
            exempt.add(frozenset((node_id, chosen[0])))
            on_top.setdefault((chosen[0], chosen[4]), []).append(node_id)
            failure = _support(node_id, category, poses[node_id], [chosen[1:]], tolerance)
            if failure is not None:
                fail(failure[0], [node_id, chosen[0]], failure[1], f"{failure[2]} (resting there, no edge)")
            continue
        allowed = set(spec.surfaces_for(category))
        if z <= tolerance:
            if spec.floor_for(category):  # rules.surfaces lets it rest on the floor (the room holds its bands)
                continue
            places = [c for c in candidates if cats[c[0]].name in allowed]
            if places:
                gap = min(abs(c[2] - z) for c in places)
                fail("unsupported", [node_id], gap,
                     f"on the floor, though a loose {category.name} rests on "
                     f"{' or '.join(sorted({cats[c[0]].name for c in places}))} in this venue "
                     "(rules.surfaces does not name the floor for it)")
            continue
        if candidates:
            gap = min(max(abs(z - c[2]), c[1].distance(Point(x, y))) for c in candidates)
        else:
            gap = z
        fail("unsupported", [node_id], gap, f"its base floats at z = {z:.3f} m over nothing that holds it")

    # a top's capacity: what lies on or in it, by the links that name it and where the others lie
    for (owner, name), children in on_top.items():
        capacity = cats[owner].tops[name].capacity
        if capacity is not None and len(set(children)) > capacity:
            children = sorted(set(children))
            fail("description", [owner, *children], None, f"{CAPACITY}: {over_capacity(name, children, capacity)}")
        headroom = cats[owner].tops[name].headroom
        for child in sorted(set(children)) if headroom is not None else ():
            over = cats[child].height - headroom  # it reaches into the shelf or the lid above the top
            if over > tolerance:
                fail("collision", [child, owner], over,
                     f"{HEADROOM}: {owner} {too_tall(name, child, cats[child].height, headroom)}: it reaches "
                     f"{over:.3f} m into what is above it")

    # what the spec lets share a place: items on or in one parent whose top shares (ingredients mixing in a
    # bowl), and items of one category that stacks held by one holder (a pile of menus in one hand)
    by_parent: dict[tuple[str, str], list[Link]] = {}
    for link in links:
        by_parent.setdefault((link.parent, link.anchor), []).append(link)
    for (parent, anchor), children in by_parent.items():
        for i, a in enumerate(children):
            for b in children[i + 1:]:
                if (anchor == "top" and _share(cats[parent], a, b)) or (
                        anchor == "hand" and cats[a.child] is cats[b.child] and cats[a.child].stacks):
                    exempt.add(frozenset((a.child, b.child)))

    for child, wearer in worn.items():
        for pair in list(exempt):
            if wearer in pair and child not in pair:
                other = next(iter(pair - {wearer}), None)
                if other is not None:
                    exempt.add(frozenset((child, other)))

    # collisions
    reach = {i: _lying_reach(cats[i]) if i in lying else _reach(cats[i]) for i in ids}
    for a_index, a in enumerate(ids):
        xa, ya = poses[a].position[0], poses[a].position[1]
        for b in ids[a_index + 1:]:
            if frozenset((a, b)) in exempt:
                continue
            xb, yb = poses[b].position[0], poses[b].position[1]
            if math.hypot(xa - xb, ya - yb) >= reach[a] + reach[b]:
                continue
            first, second = sorted((a, b))  # named in id order, whatever the order of the nodes
            depth, sa, sb, overlap = _collision(shapes[first], shapes[second])
            if depth > tolerance:
                fail("collision", [first, second], depth,
                     f"{sa.name} of {first} into {sb.name} of {second} ({overlap:.3f} m of height in common)")
    return out


def _lying_outline(category: Category) -> Footprint:
    """A character's lying body as the spec declares it (``lying``: length by width), centred on its position."""
    return Footprint("box", size=(category.lying.length, category.lying.width))


def _lying_bands(category: Category, pose) -> list[Shape]:
    """A lying character's body: its lying box from its base (the mattress) up by its depth."""
    x, y, z, yaw = _pose(pose)
    return [pose_footprint(_lying_outline(category), x, y, yaw, z, z + category.lying.depth, "lying body")]


def _lying_reach(category: Category) -> float:
    return math.hypot(category.lying.length / 2, category.lying.width / 2)


def _lying_head(category: Category, x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """Where the head of a character lying at (x, y, z) facing ``yaw`` is: its standing head point tipped back
    a quarter turn about the body's centre (``length / 2 - height`` towards the feet, ``depth / 2 + offset``
    up), as the spec language says a lying body is."""
    body, head = category.lying, category.head
    along, side = body.length / 2 - head.height, head.offset[1]
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([x + c * along - s * side, y + s * along + c * side, z + body.depth / 2 + head.offset[0]])


def _lies(category: Category, pose, parent: str, parent_category: Category, parent_pose,
          tolerance: float) -> list[tuple[str, float, str]]:
    """Whether a character lies on its bed as the bed's place to lie lays it: its body's centre at the place's
    point at the mattress (**off-anchor**), its head at the head end, along the bed (**off-anchor**: how far
    the head is from where it would be, the body turned as the place says), all of its lying body on the bed's
    footprint (**overhang**)."""
    out = []
    x, y, z, yaw = _pose(pose)
    bx, by, bz, byaw = _pose(parent_pose)
    lie = parent_category.lie
    c, s = math.cos(byaw), math.sin(byaw)
    place = np.array([bx + c * lie.offset[0] - s * lie.offset[1], by + s * lie.offset[0] + c * lie.offset[1],
                      bz + lie.height])
    gap = float(np.linalg.norm(np.array([x, y, z]) - place))
    if gap > tolerance:
        out.append(("off-anchor", gap, f"its body's centre is {gap:.3f} m from the place to lie of {parent} "
                                       f"({math.hypot(x - place[0], y - place[1]):.3f} m across, at z = {z:.3f} m "
                                       f"for the mattress at {place[2]:.3f} m)"))
    # the way it lies: its feet to the foot end, away from the way the head lies
    wanted = math.atan2(-(s * lie.head[0] + c * lie.head[1]), -(c * lie.head[0] - s * lie.head[1]))
    off = float(np.linalg.norm(_lying_head(category, x, y, z, yaw) - _lying_head(category, x, y, z, wanted)))
    if off > tolerance:
        turn = abs(math.degrees(math.remainder(yaw - wanted, 2 * math.pi)))
        out.append(("off-anchor", off, f"its head is {off:.3f} m from the head end of {parent}: it lies {turn:.0f}° "
                                       "off the way the bed lays it"))
    body = pose_footprint(_lying_outline(category), x, y, yaw).polygon
    beyond = _outside(body, pose_footprint(parent_category.footprint, bx, by, byaw).polygon)
    if beyond > tolerance:
        out.append(("overhang", beyond, f"its lying body reaches {beyond:.3f} m beyond {parent}"))
    return out


def _tops(category: Category, pose, owner: str) -> list[tuple[Polygon, float, str, str]]:
    """An instance's top surfaces posed: (polygon, world height, what to call it, the top's name)."""
    x, y, z, yaw = _pose(pose)
    return [(pose_footprint(top.footprint, x, y, yaw).polygon, z + top.height, f"the {name} of {owner}", name)
            for name, top in category.tops.items()]


def _share(owner: Category, a: Link, b: Link) -> bool:
    """Whether two children on tops of one owner may overlap: they are on one top (or a link names none) and the
    tops they are on share (the category's, where a link names none)."""
    if a.top is not None and b.top is not None and a.top != b.top:
        return False
    return all(owner.tops[link.top].shares if link.top is not None else owner.shares for link in (a, b))


def _resting_on(category: Category, pose, tops: list[tuple]) -> tuple:
    """Of ``tops`` (as :func:`_tops` gives them), the one an item lies on: nearest its base's height, then the one
    it reaches least beyond."""
    x, y, z, yaw = _pose(pose)
    footprint = pose_footprint(category.footprint, x, y, yaw).polygon
    return min(tops, key=lambda t: (abs(z - t[1]), _outside(footprint, t[0])))


def _on_floor(category: Category, pose, parent: str, parent_category: Category, parent_pose,
              anchor: str, room: Polygon, tolerance: float) -> tuple[str, float, str] | None:
    """Whether the child of a ``floor`` link rests on the floor with its footprint in the room, or the child of an
    ``under`` link on the floor its parent stands on with its footprint within the parent's: None, or (kind,
    depth, detail). That it is below what it is under is the collision check's: it is not exempt from it."""
    x, y, z, yaw = _pose(pose)
    footprint = pose_footprint(category.footprint, x, y, yaw).polygon
    if anchor == "under":
        px, py, floor, pyaw = _pose(parent_pose)
        outline, name = pose_footprint(parent_category.footprint, px, py, pyaw).polygon, f"the footprint of {parent}"
    else:
        floor, outline, name = 0.0, room, "the room"
    gap = z - floor
    if abs(gap) > tolerance:
        return ("unsupported", abs(gap), f"its base is at z = {z:.3f} m, the floor at {floor:.3f} m "
                                         f"({abs(gap):.3f} m {'above' if gap > 0 else 'below'} it)")
    beyond = _outside(footprint, outline)
    if beyond > tolerance:
        return ("overhang", beyond, f"it reaches {beyond:.3f} m beyond {name}"
                                    f"{', which it lies under' if anchor == 'under' else ''}")
    return None


def _support(node_id: str, category: Category, pose, tops: list[tuple],
             tolerance: float) -> tuple[str, float, str] | None:
    """Whether an item rests wholly on one of ``tops`` ((polygon, world height, what to call it, ...)) at its
    height: None, or (kind, depth, detail)."""
    if not tops:
        return ("unsupported", _pose(pose)[2], "its parent has no top to rest on")
    x, y, z, yaw = _pose(pose)
    footprint = pose_footprint(category.footprint, x, y, yaw).polygon
    polygon, height, name = _resting_on(category, pose, tops)[:3]
    gap = z - height
    if abs(gap) > tolerance:
        return ("unsupported", abs(gap), f"its base is at z = {z:.3f} m, {name} at {height:.3f} m "
                                         f"({abs(gap):.3f} m {'above' if gap > 0 else 'below'} it)")
    beyond = _outside(footprint, polygon)
    if not shapely.intersects_xy(polygon, x, y):  # its centre on the edge still holds it, half off
        off = polygon.distance(Point(x, y))
        return ("unsupported", beyond, f"its centre is {off:.3f} m off {name}: it would fall "
                                       f"(it reaches {beyond:.3f} m beyond the edge)")
    if beyond > tolerance:
        return ("overhang", beyond, f"it reaches {beyond:.3f} m beyond the edge of {name}")
    return None


# -- the animation --------------------------------------------------------------------------------------------


@dataclass
class _Episode:
    depth: float = 0.0
    time: float = 0.0
    first: float = math.inf
    last: float = -math.inf
    detail: str = ""


MOVED = 1e-6  # m or rad between two samples: the body moved there
# getting into and out of bed: the body between standing and lying, which neither's bands describe (a standing
# body raised to the mattress reaches into an over-bed table that the lying one passes under): not judged here
IN_BED = frozenset({"lying down", "getting up"})


def _moving(track, rows: np.ndarray) -> np.ndarray:
    """The samples ``rows`` at which a character is shown on its way: labelled ``walking``, or having moved since
    the sample before (a turn on the spot at a walk's start carries the keyframe's status, ``standing`` or
    ``pouring``, but moves the body: the user sees it all the same), but for getting into or out of bed."""
    labels = [track.labels[r] for r in rows]
    walking = np.array([label == "walking" for label in labels], dtype=bool)
    before = np.maximum(rows - 1, 0)
    step = np.hypot(*(track.positions[rows, :2] - track.positions[before, :2]).T)
    turn = np.abs(np.angle(np.exp(1j * (track.yaw[rows] - track.yaw[before]))))
    moved = ((step > MOVED) | (turn > MOVED)) & track.visible[before]
    moved &= np.array([label not in IN_BED for label in labels], dtype=bool)
    return (walking | moved) & track.visible[rows]


def _check_walks(snippet: Snippet, spec: Spec, animation: Animation, tolerance: float) -> tuple[list[Failure], int]:
    tracks = animation.tracks
    categories = {i: spec.categories[t.category] for i, t in tracks.items()}
    characters = sorted(i for i, t in tracks.items() if t.kind == CHARACTER)
    furniture = sorted(i for i, c in categories.items() if c.kind == "furniture")
    torsos = {}
    for i in characters:
        band = categories[i].torso  # the band named torso, else its widest
        fp = band.footprint
        if fp.shape == "circle":
            torsos[i] = (fp.offset, fp.radius, band.low, band.high)
        else:
            torsos[i] = (fp.centroid(), max(math.hypot(px - fp.centroid()[0], py - fp.centroid()[1])
                                            for px, py in fp.polygon()), band.low, band.high)
    reach = {i: _reach(categories[i]) for i in tracks}
    # a character lying in bed (at the samples it hangs on a bed's place to lie) is its lying body: a walker keeps
    # clear of that as of furniture, not of a standing torso at the middle of the bed
    lies = {i: np.array([anchor == "lie" for anchor in tracks[i].anchors], dtype=bool)
            if len(tracks[i].anchors) and categories[i].lying is not None else np.zeros(len(animation.times), bool)
            for i in characters}
    for i in characters:
        if lies[i].any():
            reach[i] = max(reach[i], _lying_reach(categories[i]))
    frames = [int(f) for f in animation.keyframe_frames]
    hold = animation.hold_frames
    failures: list[Failure] = []
    checked = 0

    def centres(i: str, rows: np.ndarray) -> np.ndarray:
        track = tracks[i]
        (ox, oy), _, _, _ = torsos[i]
        yaw = track.yaw[rows]
        return np.column_stack([track.positions[rows, 0] + np.cos(yaw) * ox - np.sin(yaw) * oy,
                                track.positions[rows, 1] + np.sin(yaw) * ox + np.cos(yaw) * oy])

    def bands_at(i: str, row: int) -> list[Shape]:
        track = tracks[i]
        x, y, z = (float(v) for v in track.positions[row])
        yaw = float(track.yaw[row])
        if i in lies and lies[i][row]:
            return _lying_bands(categories[i], CharacterPose((x, y, z), yaw))
        return [pose_footprint(b.footprint, x, y, yaw, z + b.low, z + b.high, b.name) for b in categories[i].bands]

    for k in range(len(frames) - 1):
        rows = np.arange(frames[k] + hold, frames[k + 1])
        if len(rows) == 0:
            continue
        checked += len(rows)
        ends = np.array([frames[k], frames[k + 1]])
        walking = {i: _moving(tracks[i], rows) for i in characters}
        # walker-clearance: torso circles of a walker and any other character
        for x_index, a in enumerate(characters):
            for b in characters[x_index + 1:]:
                both = (tracks[a].visible[rows] & tracks[b].visible[rows] & (walking[a] | walking[b])
                        & ~lies[a][rows] & ~lies[b][rows])  # one lying in bed: below, with the furniture
                if not both.any():
                    continue
                (_, ra, la, ha), (_, rb, lb, hb) = torsos[a], torsos[b]
                za, zb = tracks[a].positions[rows, 2], tracks[b].positions[rows, 2]
                meets = np.minimum(za + ha, zb + hb) - np.maximum(za + la, zb + lb) > VERTICAL_CONTACT
                distance = np.hypot(*(centres(a, rows) - centres(b, rows)).T)
                overlap = np.where(both & meets, ra + rb - distance, -np.inf)
                worst = int(np.argmax(overlap))
                if overlap[worst] <= tolerance:
                    continue
                shown = tracks[a].visible[ends] & tracks[b].visible[ends]
                at_ends = np.where(shown, ra + rb - np.hypot(*(centres(a, ends) - centres(b, ends)).T), 0.0)
                if overlap[worst] <= max(float(at_ends.max()), 0.0) + tolerance:
                    continue  # no worse than a keyframe it joins (reported there)
                bad = rows[overlap > tolerance]
                times = animation.times
                failures.append(Failure(
                    "walker-clearance", (a, b), float(overlap[worst]), time=float(times[rows[worst]]),
                    detail=f"torso centres {distance[worst]:.3f} m apart (radii {ra:g} + {rb:g} m), "
                           f"overlapping from {times[bad[0]]:.2f} s to {times[bad[-1]]:.2f} s, walking from "
                           f"keyframe {k + 1} to {k + 2}"))
        # walker-collision: a walker's bands against furniture
        linked = set()
        for frame in (k, k + 1):
            for link in attachments(spec, snippet.keyframes, frame):
                linked.add(frozenset((link.child, link.parent)))
        in_bed = [i for i in characters if lies[i][rows].any()]
        for a in characters:
            if not walking[a].any():
                continue
            for f in furniture + [i for i in in_bed if i != a]:
                if frozenset((a, f)) in linked:
                    continue
                episode = _Episode()
                there = tracks[f].visible[rows] & (lies[f][rows] if f in lies else True)
                # only the samples where the two come within reach of each other (all at once, then one by one)
                gap = tracks[a].positions[rows, :2] - tracks[f].positions[rows, :2]
                within = np.hypot(gap[:, 0], gap[:, 1]) < reach[a] + reach[f]
                for j in np.flatnonzero(walking[a] & there & within):
                    row = int(rows[j])
                    depth, sa, sf, _ = _collision(bands_at(a, row), bands_at(f, row))
                    if depth > tolerance:
                        t = float(animation.times[row])
                        episode.first, episode.last = min(episode.first, t), max(episode.last, t)
                        if depth > episode.depth:
                            episode.depth, episode.time = depth, t
                            episode.detail = f"{sa.name} of {a} into {sf.name} of {f}"
                if episode.depth <= tolerance:
                    continue
                at_ends = max((_collision(bands_at(a, int(r)), bands_at(f, int(r)))[0] for r in ends
                               if tracks[a].visible[r] and tracks[f].visible[r]
                               and (f not in lies or lies[f][r])), default=0.0)
                if episode.depth <= at_ends + tolerance:
                    continue
                failures.append(Failure(
                    "walker-collision", (a, f), episode.depth, time=episode.time,
                    detail=f"{episode.detail}, from {episode.first:.2f} s to {episode.last:.2f} s, walking from "
                           f"keyframe {k + 1} to {k + 2}"))
    return failures, checked
