"""Animation between keyframes (section 6: "intermediate animation states are interpolated").

``animate(snippet, spec)`` turns an instantiated snippet (a pose per instance per keyframe) into an
:class:`Animation`: every instance sampled at ``fps`` over a timeline that holds each keyframe for
``hold`` seconds (the pose there is the keyframe's, exactly) and moves between them.

How the instances move between keyframe k and k + 1:

* A character whose placement changes (it is not seated on the same chair at both ends) **walks**:
  a shortest path on an occupancy grid of the room, around the furniture footprints of the spec and
  the characters that stand still, each inflated by the walker's radius (Dijkstra; blocked cells are
  expensive rather than forbidden, so a walk that starts or ends close to furniture, or inside an
  inflated zone, still has a path and leaves it the shortest way). The grid path is pulled straight
  wherever a straight segment is no worse, then walked at ``speed`` with a trapezoid speed profile.
  The body first turns on the spot toward the way it walks, turns with the path (at most
  ``turn_rate``), and at the end turns into the keyframe's body yaw; the head relaxes to the front
  while walking and turns into the keyframe's head yaw at the end. A character that only shifts a
  little (under ``step`` metres) steps there without turning to the walking direction.
* Attached instances (section 6.1.3: a sitter on its seat, an item in a hand, an item ``above`` a
  surface) keep their pose relative to the parent and follow the parent's motion. An item that changes
  parent (picked up, put down, handed over) follows the old placement, then the new one, and is passed
  over during ``grasp`` seconds around the moment the two placements are closest (a waiter picking a
  plate up from the table he stands at takes it at once; putting one down happens on arrival).
* Everything else (furniture, loose items) eases from one pose to the next.
* The transition lasts as long as its longest walk or turn (at least ``min_transition`` seconds).
* An instance added in keyframe k + 1 appears when k + 1 is reached; one removed disappears when the
  transition from k starts.

Each instance gets a symbolic animation label per sample: the keyframe's self statuses (the most
specific one: ``eating`` over ``sitting``), ``walking`` while a character actually moves, otherwise
``sitting`` (on a seat) / ``standing`` for characters and ``held`` / ``idle`` for objects.

Yaws in the tracks lie in (-π, π]: compare them with wrapped differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from constraints import geometry as geo
from constraints.compiler import compile_constraints
from dsl.spec import Category, Spec
from snippet.errors import UserError
from snippet.model import CHARACTER, OBJECT, POSTURES, Snippet, shortest_turn, wrap_angle
from snippet.state import HEAD, YAW, X, Y, Z, pose_row

MIN_SPEED = 1e-4  # metres per sample below which a character counts as standing still


@dataclass(frozen=True)
class Track:
    """One instance over the whole animation, one entry per sample.

    ``anchors`` says how the instance hangs on its ``parent`` (``seat``, ``hand``, ``top``,
    ``position``; ``surface`` for a loose item resting on a furniture top), None when free.
    """

    id: str
    category: str
    kind: str  # "character" | "object"
    positions: np.ndarray  # (T, 3) world metres
    yaw: np.ndarray  # (T,) world yaw of the body (character) or of the object, radians
    head: np.ndarray  # (T,) head yaw relative to the body; zeros for objects
    visible: np.ndarray  # (T,) bool: the instance exists
    labels: tuple[str, ...]  # (T,) symbolic animation label
    parent: tuple[str | None, ...]  # (T,) who holds / seats / carries it, None when free
    anchors: tuple[str | None, ...] = ()  # (T,) the attachment's anchor, None when free


@dataclass(frozen=True)
class InstanceState:
    """One instance at one time (see :meth:`Animation.at`)."""

    position: tuple[float, float, float]
    yaw: float
    head: float
    visible: bool
    label: str
    parent: str | None
    anchor: str | None


@dataclass(frozen=True)
class Animation:
    """Sampled tracks of every instance of a snippet, with the times its keyframes are shown.

    ``keyframe_times[k]`` is the first sample of keyframe k's hold (``keyframe_frames[k]`` its index):
    from there for ``hold`` seconds every pose equals keyframe k's pose.
    """

    times: np.ndarray  # (T,) seconds, increasing
    keyframe_times: np.ndarray  # (K,)
    tracks: dict[str, Track]
    fps: float
    keyframe_frames: np.ndarray = None  # (K,) sample index of each keyframe
    hold_frames: int = 1  # samples each keyframe is held

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if len(self.times) else 0.0

    def keyframe_at(self, index: int) -> int | None:
        """The keyframe held at sample ``index``, or None during a transition."""
        for k, start in enumerate(self.keyframe_frames):
            if start <= index < start + self.hold_frames:
                return k
        return None

    def at(self, t: float) -> dict[str, InstanceState]:
        """Every instance at time ``t`` (clamped to the animation), interpolated between samples;
        labels, parents and visibility are those of the sample at or before ``t``."""
        n = len(self.times)
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        i = min(max(i, 0), n - 1)
        j = min(i + 1, n - 1)
        span = self.times[j] - self.times[i]
        w = 0.0 if j == i or span <= 0 else float(np.clip((t - self.times[i]) / span, 0.0, 1.0))
        out = {}
        for node_id, track in self.tracks.items():
            p = track.positions[i] + w * (track.positions[j] - track.positions[i]) if w else track.positions[i]
            yaw = float(track.yaw[i]) + w * wrap_angle(float(track.yaw[j] - track.yaw[i])) if w else float(track.yaw[i])
            head = float(track.head[i]) + w * float(track.head[j] - track.head[i]) if w else float(track.head[i])
            out[node_id] = InstanceState(tuple(float(x) for x in p), wrap_angle(yaw) if w else yaw, head,
                                         bool(track.visible[i]), track.labels[i], track.parent[i],
                                         track.anchors[i] if track.anchors else None)
        return out


# -- the entry point -------------------------------------------------------------------------------------------


def animate(snippet: Snippet, spec: Spec, *, fps: float = 20.0, hold: float = 1.0, speed: float = 1.2,
            accel: float = 1.5, turn_rate: float = math.pi, step: float = 0.3, grasp: float = 0.5,
            min_transition: float = 0.5, resolution: float = 0.05) -> Animation:
    """Interpolate an instantiated snippet into an animation (deterministic: no randomness).

    Parameters
    ----------
    snippet : an instantiated :class:`~snippet.model.Snippet` (with ``poses``).
    spec : the checked venue spec whose geometry (footprints, anchors) and attachments apply.
    fps : samples per second.
    hold : seconds each keyframe is held still.
    speed, accel : walking speed (m/s) and acceleration (m/s²).
    turn_rate : the fastest a body or head turns (rad/s): no sample turns a character by more than
        ``turn_rate / fps``.
    step : a character moving less than this (metres) steps over without turning to walk.
    grasp : seconds an item takes to pass from one holder / surface to the next.
    min_transition : the shortest transition (seconds).
    resolution : cell size of the walking grid (metres).

    Raises
    ------
    UserError
        The snippet has no poses, or its venue or categories do not fit the spec.
    """
    if snippet.poses is None:
        raise UserError("the snippet has no poses: instantiate it first (snippet instantiate KEYFRAMES "
                        "--spec SPEC -o SNIPPET)")
    if snippet.venue != spec.venue:
        raise UserError(f"the snippet is for venue {snippet.venue!r}, the spec ({spec.path}) for {spec.venue!r}")
    if fps <= 0 or hold < 0 or speed <= 0 or accel <= 0 or turn_rate <= 0 or resolution <= 0:
        raise ValueError("fps, speed, accel, turn_rate and resolution must be positive and hold not negative")
    compiled = compile_constraints(spec, snippet.keyframes)
    return _Animator(snippet, spec, compiled, fps=fps, hold=hold, speed=speed, accel=accel, turn_rate=turn_rate,
                     step=step, grasp=grasp, min_transition=min_transition, resolution=resolution).run()


# -- poses as arrays -----------------------------------------------------------------------------------------


def relative_pose(parent: np.ndarray, child: np.ndarray) -> np.ndarray:
    """The child's pose in its parent's local frame (rows ``(..., 5)``).

    >>> rel = relative_pose(np.array([1.0, 0, 0, np.pi / 2, 0]), np.array([1.0, 2, 0.5, np.pi / 2, 0.1]))
    >>> np.round(rel, 6).tolist()
    [2.0, 0.0, 0.5, 0.0, 0.1]
    """
    parent, child = np.asarray(parent, float), np.asarray(child, float)
    lx, ly = geo.to_local(geo.ArrayPoses(parent), child[..., X], child[..., Y])
    out = np.array(child, dtype=float, copy=True)
    out[..., X], out[..., Y] = lx, ly
    out[..., Z] = child[..., Z] - parent[..., Z]
    out[..., YAW] = child[..., YAW] - parent[..., YAW]
    return out


def compose_pose(parent: np.ndarray, relative: np.ndarray) -> np.ndarray:
    """The world pose of a child given its parent's pose and its pose relative to the parent.

    >>> parent = np.array([1.0, 0, 0, np.pi / 2, 0])
    >>> child = np.array([1.0, 2, 0.5, 0.3, 0.1])
    >>> bool(np.allclose(compose_pose(parent, relative_pose(parent, child)), child))
    True
    """
    parent, relative = np.asarray(parent, float), np.asarray(relative, float)
    poses = geo.ArrayPoses(parent)
    dx, dy = geo.rotate(poses, relative[..., X], relative[..., Y])
    out = np.array(np.broadcast_to(relative, np.broadcast_shapes(parent.shape, relative.shape)), dtype=float)
    out[..., X] = parent[..., X] + dx
    out[..., Y] = parent[..., Y] + dy
    out[..., Z] = parent[..., Z] + relative[..., Z]
    out[..., YAW] = parent[..., YAW] + relative[..., YAW]
    return out


def _ease(w):
    """Smoothstep: 0 -> 0, 1 -> 1, zero slope at both ends."""
    w = np.clip(w, 0.0, 1.0)
    return w * w * (3.0 - 2.0 * w)


def _blend(a: np.ndarray, b: np.ndarray, w) -> np.ndarray:
    """Poses between a and b (w in [0, 1]); yaws along the shorter arc."""
    w = np.asarray(w, float)[..., None] if np.ndim(w) else w
    out = a + (b - a) * w
    dyaw = shortest_turn(a[..., YAW], b[..., YAW])
    out[..., YAW] = a[..., YAW] + dyaw * (w[..., 0] if np.ndim(w) else w)
    return out


def _approach(current: float, target: float, limit: float, circular: bool) -> float:
    """One rate-limited step from ``current`` toward ``target`` (exactly ``target`` once within reach)."""
    diff = wrap_angle(target - current) if circular else target - current
    if abs(diff) <= limit:
        return target
    return current + math.copysign(limit, diff)


# -- walking -------------------------------------------------------------------------------------------------


class _Grid:
    """Cell centres of the room at a resolution, and the 8-neighbour steps between them."""

    def __init__(self, room: tuple[float, float], resolution: float):
        self.hx, self.hy = room[0] / 2, room[1] / 2
        self.nx = max(2, int(math.ceil(room[0] / resolution)))
        self.ny = max(2, int(math.ceil(room[1] / resolution)))
        self.rx, self.ry = room[0] / self.nx, room[1] / self.ny
        xs = -self.hx + self.rx * (np.arange(self.nx) + 0.5)
        ys = -self.hy + self.ry * (np.arange(self.ny) + 0.5)
        self.gx, self.gy = np.meshgrid(xs, ys)  # (ny, nx)
        self.walls = np.minimum(self.hx - np.abs(self.gx), self.hy - np.abs(self.gy))
        index = np.arange(self.nx * self.ny).reshape(self.ny, self.nx)
        sources, targets, lengths = [], [], []
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dx == 0 and dy == 0:
                    continue
                a = index[max(0, -dy):self.ny - max(0, dy), max(0, -dx):self.nx - max(0, dx)]
                b = index[max(0, dy):self.ny + min(0, dy) or None, max(0, dx):self.nx + min(0, dx) or None]
                sources.append(a.ravel())
                targets.append(b.ravel())
                lengths.append(np.full(a.size, math.hypot(dx * self.rx, dy * self.ry)))
        self.sources = np.concatenate(sources)
        self.targets = np.concatenate(targets)
        self.lengths = np.concatenate(lengths)

    def cell(self, x: float, y: float) -> tuple[int, int]:
        i = int(np.clip(math.floor((y + self.hy) / self.ry), 0, self.ny - 1))
        j = int(np.clip(math.floor((x + self.hx) / self.rx), 0, self.nx - 1))
        return i, j

    def cells(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i = np.clip(np.floor((y + self.hy) / self.ry).astype(int), 0, self.ny - 1)
        j = np.clip(np.floor((x + self.hx) / self.rx).astype(int), 0, self.nx - 1)
        return i, j

    def centre(self, flat: int) -> np.ndarray:
        i, j = divmod(int(flat), self.nx)
        return np.array([self.gx[i, j], self.gy[i, j]])


def walking_cost(clearance: np.ndarray, radius: float, margin: float = 0.1) -> np.ndarray:
    """Cost per metre of walking through a place ``clearance`` metres from the nearest obstacle.

    1 in the open; up to 5 within ``margin`` of the inflated obstacles (paths keep a little off the
    furniture); from 200 upwards where the walker's body would overlap an obstacle, growing with the
    depth so that a walk starting inside leaves the shortest way.

    >>> walking_cost(np.array([1.0, 0.3, 0.25, 0.1, 0.0]), 0.25).round(2).tolist()
    [1.0, 3.0, 5.0, 350.0, 450.0]
    """
    clearance = np.asarray(clearance, float)
    near = 1.0 + 4.0 * np.clip((radius + margin - clearance) / margin, 0.0, 1.0)
    return np.where(clearance < radius, 200.0 + 1000.0 * (radius - clearance), near)


class _Planner:
    """Shortest walks in one transition, around the obstacles of that transition."""

    def __init__(self, grid: _Grid, obstacles: dict[str, np.ndarray]):
        self.grid = grid
        self.obstacles = obstacles  # id -> clearance field (ny, nx): distance to the obstacle's footprint

    def cost_field(self, radius: float, exclude: set[str]) -> np.ndarray:
        clearance = self.grid.walls.copy()
        for node_id, field in self.obstacles.items():
            if node_id not in exclude:
                np.minimum(clearance, field, out=clearance)
        return walking_cost(clearance, radius)

    def path(self, start: np.ndarray, goal: np.ndarray, radius: float, exclude: set[str]) -> np.ndarray:
        """A walk from ``start`` to ``goal`` (planar points): a polyline ``(M, 2)`` that begins and ends
        exactly there."""
        grid = self.grid
        cost = self.cost_field(radius, exclude)
        flat = cost.ravel()
        weights = grid.lengths * 0.5 * (flat[grid.sources] + flat[grid.targets])
        n = grid.nx * grid.ny
        graph = csr_matrix((weights, (grid.sources, grid.targets)), shape=(n, n))
        si, sj = grid.cell(*start)
        gi, gj = grid.cell(*goal)
        source, target = si * grid.nx + sj, gi * grid.nx + gj
        _, predecessors = dijkstra(graph, directed=True, indices=source, return_predecessors=True)
        cells = [target]
        while cells[-1] != source:
            previous = predecessors[cells[-1]]
            if previous < 0:  # unreachable: cannot happen on a connected grid, but never loop forever
                cells = [target, source]
                break
            cells.append(int(previous))
        cells.reverse()
        points = np.array([grid.centre(c) for c in cells])
        points[0], points[-1] = start, goal
        point_cost = flat[np.asarray(cells)]
        return self._pull(points, point_cost, cost)

    def _segment_cost(self, cost: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        length = float(np.hypot(*(b - a)))
        n = max(2, int(math.ceil(length / (0.5 * min(self.grid.rx, self.grid.ry)))) + 1)
        w = np.linspace(0.0, 1.0, n)
        i, j = self.grid.cells(a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]))
        return float(cost[i, j].max())

    def _pull(self, points: np.ndarray, point_cost: np.ndarray, cost: np.ndarray) -> np.ndarray:
        """String pulling: from each corner, go straight to the farthest later point of the grid path
        whose straight segment crosses nothing costlier than the stretch of path it replaces."""
        out = [points[0]]
        i, n = 0, len(points)
        while i < n - 1:
            best = i + 1
            j = i + 2
            while j < n:
                worst = float(point_cost[i:j + 1].max())
                if self._segment_cost(cost, points[i], points[j]) <= worst + 1e-9:
                    best = j
                    j += 1
                else:
                    break
            out.append(points[best])
            i = best
        return np.array(out)


def _trapezoid(length: float, speed: float, accel: float) -> tuple[float, callable]:
    """Duration and distance-travelled function of a walk that speeds up, cruises and slows down."""
    if length <= 0:
        return 0.0, lambda t: 0.0
    t_acc = speed / accel
    if length < speed * t_acc:  # never reaches full speed: a triangle
        t_half = math.sqrt(length / accel)
        total = 2 * t_half

        def s_triangle(t):
            t = min(max(t, 0.0), total)
            if t <= t_half:
                return 0.5 * accel * t * t
            r = total - t
            return length - 0.5 * accel * r * r
        return total, s_triangle
    cruise = (length - speed * t_acc) / speed
    total = 2 * t_acc + cruise

    def s_trapezoid(t):
        t = min(max(t, 0.0), total)
        if t <= t_acc:
            return 0.5 * accel * t * t
        if t <= t_acc + cruise:
            return 0.5 * speed * t_acc + speed * (t - t_acc)
        r = total - t
        return length - 0.5 * accel * r * r
    return total, s_trapezoid


def _along(points: np.ndarray, cumulative: np.ndarray, s: float) -> np.ndarray:
    return np.array([np.interp(s, cumulative, points[:, 0]), np.interp(s, cumulative, points[:, 1])])


# -- the animator ----------------------------------------------------------------------------------------------


@dataclass
class _Placement:
    parent: str | None = None
    anchor: str | None = None


class _Animator:
    def __init__(self, snippet: Snippet, spec: Spec, compiled, *, fps, hold, speed, accel, turn_rate, step, grasp,
                 min_transition, resolution):
        self.snippet = snippet
        self.spec = spec
        self.fps = float(fps)
        self.hold_frames = max(1, int(round(hold * fps)))
        self.speed, self.accel = speed, accel
        self.turn_step = turn_rate / fps  # radians per sample
        self.step = step
        self.grasp_frames = max(1, int(round(grasp * fps)))
        self.min_frames = max(1, int(round(min_transition * fps)))
        self.ids = list(compiled.instances)
        self.categories: dict[str, Category] = dict(zip(compiled.instances, compiled.categories, strict=True))
        self.poses = [{i: pose_row(p) for i, p in frame.items()} for frame in snippet.poses]
        for k, frame in enumerate(snippet.keyframes):
            missing = [n.id for n in frame.nodes if n.id not in self.poses[k]]
            if missing:
                raise UserError(f"$.poses[{k}]: no pose for {', '.join(missing)} (every node of a keyframe needs one)")
        self.placements = self._placements(compiled)
        self.grid = _Grid(spec.room_size, resolution)
        self.shapes = {i: geo.LocalShape.from_footprint(c.footprint) for i, c in self.categories.items()}

    # -- who hangs on whom --------------------------------------------------------------------------------

    def _placements(self, compiled) -> list[dict[str, _Placement]]:
        out = [{n.id: _Placement() for n in frame.nodes} for frame in self.snippet.keyframes]
        for a in compiled.attachments:
            out[a.frame][a.child] = _Placement(a.parent, a.anchor)
        # a loose item above the floor rests on a furniture top (the solver binds it to one, section
        # 6.2.1, but the snippet file does not say which): find it, so that it rides along
        for k, frame in enumerate(self.snippet.keyframes):
            for node in frame.nodes:
                category = self.categories[node.id]
                if category.kind != "item" or out[k][node.id].parent is not None:
                    continue
                pose = self.poses[k][node.id]
                if pose[Z] <= 1e-3:
                    continue
                support = self._support(k, pose)
                if support is not None:
                    out[k][node.id] = _Placement(support, "surface")
        return out

    def _support(self, k: int, pose: np.ndarray) -> str | None:
        for other in self.snippet.keyframes[k].nodes:
            category = self.categories[other.id]
            if category.kind != "furniture":
                continue
            base = self.poses[k][other.id]
            for top in category.tops.values():
                if abs(base[Z] + top.height - pose[Z]) > 0.02:
                    continue
                shape = geo.pose_shape(geo.LocalShape.from_footprint(top.footprint), base)
                # one-element arrays: the polygon distance works in place, which numpy scalars refuse
                if float(geo.distance_xy(shape, pose[X:X + 1], pose[Y:Y + 1])[0]) <= 1e-6:
                    return other.id
        return None

    # -- labels --------------------------------------------------------------------------------------------------

    def label(self, k: int, node_id: str) -> str:
        statuses = self.snippet.keyframes[k].statuses(node_id)
        specific = sorted(s for s in statuses if s not in POSTURES)
        if specific:
            return specific[0]
        placement = self.placements[k][node_id]
        for posture in POSTURES:
            if posture in statuses:
                return posture
        if self.categories[node_id].is_character:
            return "sitting" if placement.anchor == "seat" else "standing"
        return "held" if placement.anchor == "hand" else "idle"

    # -- the timeline ------------------------------------------------------------------------------------------

    def run(self) -> Animation:
        K = len(self.snippet.keyframes)
        columns: dict[str, list[np.ndarray]] = {i: [] for i in self.ids}
        visible: dict[str, list[bool]] = {i: [] for i in self.ids}
        labels: dict[str, list[str]] = {i: [] for i in self.ids}
        parents: dict[str, list[str | None]] = {i: [] for i in self.ids}
        anchors: dict[str, list[str | None]] = {i: [] for i in self.ids}
        first = {i: next(k for k in range(K) if i in self.poses[k]) for i in self.ids}
        last_seen = {i: self.poses[first[i]][i] for i in self.ids}
        keyframe_frames = []
        n = 0
        for k in range(K):
            keyframe_frames.append(n)
            for node_id in self.ids:
                present = node_id in self.poses[k]
                pose = self.poses[k][node_id] if present else last_seen[node_id]
                placement = self.placements[k][node_id] if present else _Placement()
                for _ in range(self.hold_frames):
                    columns[node_id].append(pose)
                    visible[node_id].append(present)
                    labels[node_id].append(self.label(k, node_id) if present else "absent")
                    parents[node_id].append(placement.parent)
                    anchors[node_id].append(placement.anchor)
                if present:
                    last_seen[node_id] = pose
            n += self.hold_frames
            if k == K - 1:
                break
            segment = self._transition(k)
            length = segment.frames
            for node_id in self.ids:
                entry = segment.tracks.get(node_id)
                for j in range(1, length):
                    if entry is None:  # in neither keyframe: hidden where it was last seen
                        columns[node_id].append(last_seen[node_id])
                        visible[node_id].append(False)
                        labels[node_id].append("absent")
                        parents[node_id].append(None)
                        anchors[node_id].append(None)
                    else:
                        columns[node_id].append(entry.poses[j])
                        visible[node_id].append(entry.visible[j])
                        labels[node_id].append(entry.labels[j])
                        parents[node_id].append(entry.parents[j])
                        anchors[node_id].append(entry.anchors[j])
            n += length - 1
        times = np.arange(n) / self.fps
        frames = np.array(keyframe_frames, dtype=int)
        tracks = {}
        for node_id in self.ids:
            rows = np.array(columns[node_id])
            yaw = rows[:, YAW].copy()
            # transition samples wrapped into (-π, π]; keyframe samples are the keyframe's own numbers
            held = np.zeros(n, dtype=bool)
            for start in frames:
                held[start:start + self.hold_frames] = True
            yaw[~held] = np.remainder(yaw[~held] + np.pi, 2 * np.pi) - np.pi
            yaw[~held & (yaw == -np.pi)] = np.pi
            category = self.categories[node_id]
            tracks[node_id] = Track(
                id=node_id, category=category.name, kind=CHARACTER if category.is_character else OBJECT,
                positions=rows[:, [X, Y, Z]].copy(), yaw=yaw,
                head=rows[:, HEAD].copy() if category.is_character else np.zeros(n),
                visible=np.array(visible[node_id], dtype=bool), labels=tuple(labels[node_id]),
                parent=tuple(parents[node_id]), anchors=tuple(anchors[node_id]))
        return Animation(times=times, keyframe_times=times[frames], tracks=tracks, fps=self.fps,
                         keyframe_frames=frames, hold_frames=self.hold_frames)

    # -- one transition ---------------------------------------------------------------------------------------

    def _transition(self, k: int) -> _Segment:
        a, b = self.poses[k], self.poses[k + 1]
        pa, pb = self.placements[k], self.placements[k + 1]
        both = [i for i in self.ids if i in a and i in b]
        characters = [i for i in both if self.categories[i].is_character]
        walkers = [i for i in characters
                   if not (pa[i].parent is not None and pa[i].parent == pb[i].parent and pa[i].anchor == pb[i].anchor)]
        movers = {i for i in walkers if np.hypot(*(b[i][:2] - a[i][:2])) > 1e-3}
        planner = self._planner(k, movers)
        own: dict[str, _Motion] = {}
        for i in walkers:
            own[i] = self._walk(k, i, planner)
        for i in characters:
            if i not in own:  # seated on the same seat at both ends: turns in its seat
                own[i] = self._turn_in_place(relative_pose(a[pa[i].parent], a[i]),
                                             relative_pose(b[pb[i].parent], b[i]))
        frames = max([self.min_frames] + [len(m.poses) - 1 for m in own.values()])
        segment = _Segment(frames)
        for i in self.ids:
            if i in a or i in b:
                self._resolve(k, i, segment, own)
        return segment

    def _planner(self, k: int, movers: set[str]) -> _Planner:
        """Obstacles of a transition: furniture in either keyframe, and characters that stay put."""
        fields = {}
        for frame in (k, k + 1):
            for node in self.snippet.keyframes[frame].nodes:
                category = self.categories[node.id]
                if category.kind == "item" or node.id in movers:
                    continue
                key = node.id if frame == k else f"{node.id}@next"
                if frame == k + 1 and node.id in self.poses[k] and np.array_equal(
                        self.poses[k][node.id], self.poses[k + 1][node.id]):
                    continue  # the same obstacle at both ends
                shape = geo.pose_shape(self.shapes[node.id], self.poses[frame][node.id])
                fields[key] = geo.distance_xy(shape, self.grid.gx, self.grid.gy)
        return _Planner(self.grid, fields)

    def _turn_in_place(self, start: np.ndarray, end: np.ndarray) -> _Motion:
        """A pose that turns body and head (rate-limited) and shifts (eased) from start to end, in
        whatever frame both are given."""
        shift = float(np.linalg.norm(end[:3] - start[:3]))
        move_frames = int(math.ceil(shift / self.speed * self.fps)) if shift > 0 else 0
        poses = [start.copy()]
        current = start.copy()
        j = 0
        while True:
            j += 1
            done_turn = current[YAW] == end[YAW] and current[HEAD] == end[HEAD]
            if done_turn and j > move_frames:
                break
            current = current.copy()
            current[YAW] = _approach(current[YAW], end[YAW], self.turn_step, True)
            current[HEAD] = _approach(current[HEAD], end[HEAD], self.turn_step, False)
            w = _ease(j / move_frames) if move_frames else 1.0
            current[[X, Y, Z]] = start[[X, Y, Z]] + w * (end[[X, Y, Z]] - start[[X, Y, Z]])
            poses.append(current)
        poses[-1] = end.copy()
        moving = [False] + [bool(np.linalg.norm(poses[t][:2] - poses[t - 1][:2]) > MIN_SPEED)
                            for t in range(1, len(poses))]
        return _Motion(poses, moving)

    def _walk(self, k: int, node_id: str, planner: _Planner) -> _Motion:
        start, end = self.poses[k][node_id], self.poses[k + 1][node_id]
        distance = float(np.hypot(*(end[:2] - start[:2])))
        if distance < self.step:
            return self._turn_in_place(start, end)
        radius = self.categories[node_id].radius
        # its own seats (left or reached) are no obstacle, nor is the walker itself
        exclude = {node_id, f"{node_id}@next"}
        for placement in (self.placements[k][node_id], self.placements[k + 1][node_id]):
            if placement.parent is not None:
                exclude |= {placement.parent, f"{placement.parent}@next"}
        points = planner.path(start[:2], end[:2], radius, exclude)
        cumulative = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
        length = float(cumulative[-1])
        total, travelled = _trapezoid(length, self.speed, self.accel)

        def heading(s: float) -> float:
            here = _along(points, cumulative, s)
            ahead = _along(points, cumulative, min(s + 0.4, length))
            if np.hypot(*(ahead - here)) < 1e-6:
                ahead, here = points[-1], points[-2]
            return math.atan2(ahead[1] - here[1], ahead[0] - here[0])

        poses = [start.copy()]
        moving = [False]
        current = start.copy()
        # turn on the spot toward the way out, the head to the front
        target = heading(0.0)
        while abs(wrap_angle(target - current[YAW])) > math.radians(30) or current[HEAD] != 0.0:
            current = current.copy()
            current[YAW] = _approach(current[YAW], target, self.turn_step, True)
            current[HEAD] = _approach(current[HEAD], 0.0, self.turn_step, False)
            poses.append(current)
            moving.append(False)
            if len(poses) > 10 * self.fps:  # pragma: no cover - a turn takes at most π / turn_rate
                break
        # walk, turning with the path
        walk_frames = int(math.ceil(total * self.fps))
        for j in range(1, walk_frames + 1):
            s = travelled(j / self.fps) if j < walk_frames else length
            current = current.copy()
            current[[X, Y]] = _along(points, cumulative, s)
            current[Z] = start[Z] + (end[Z] - start[Z]) * (s / length if length > 0 else 1.0)
            if s < length - 1e-6:
                current[YAW] = _approach(current[YAW], heading(s), self.turn_step, True)
            poses.append(current)
            moving.append(True)
        current = current.copy()
        current[[X, Y, Z]] = end[[X, Y, Z]]
        # turn into the keyframe's body and head yaw
        while current[YAW] != end[YAW] or current[HEAD] != end[HEAD]:
            current = current.copy()
            current[YAW] = _approach(current[YAW], end[YAW], self.turn_step, True)
            current[HEAD] = _approach(current[HEAD], end[HEAD], self.turn_step, False)
            poses.append(current)
            moving.append(False)
        poses[-1] = end.copy()
        return _Motion(poses, moving, path=points)

    # -- everyone's samples in one transition --------------------------------------------------------------------

    def _resolve(self, k: int, node_id: str, segment: _Segment, own: dict[str, _Motion]) -> _Entry:
        """The samples 0..frames of one instance (computing its parents' first)."""
        if node_id in segment.tracks:
            return segment.tracks[node_id]
        n = segment.frames
        a, b = self.poses[k], self.poses[k + 1]
        pa = self.placements[k].get(node_id, _Placement())
        pb = self.placements[k + 1].get(node_id, _Placement())
        in_a, in_b = node_id in a, node_id in b
        label_a = self.label(k, node_id) if in_a else "absent"
        label_b = self.label(k + 1, node_id) if in_b else "absent"
        if not (in_a and in_b):
            pose = a[node_id] if in_a else b[node_id]
            placement = pa if in_a else pb
            hidden = [None] * (n - 1)  # a hidden instance hangs on nobody
            entry = _Entry([pose] * (n + 1), [in_a] + [False] * (n - 1) + [in_b],
                           [label_a] + ["absent"] * (n - 1) + [label_b],
                           [placement.parent] + hidden + [placement.parent],
                           [placement.anchor] + hidden + [placement.anchor])
            segment.tracks[node_id] = entry
            return entry

        if node_id in own:
            motion = own[node_id]
            samples = motion.poses + [motion.poses[-1]] * (n + 1 - len(motion.poses))
            moving = motion.moving + [False] * (n + 1 - len(motion.moving))
            if pa.parent is not None and pa.parent == pb.parent and pa.anchor == pb.anchor:
                parent = self._resolve(k, pa.parent, segment, own)
                poses = [compose_pose(parent.poses[j], samples[j]) for j in range(n + 1)]
                parent_ids, anchor_ids = [pa.parent] * (n + 1), [pa.anchor] * (n + 1)
                labels = [label_a if j < n / 2 else label_b for j in range(n + 1)]
            else:
                poses = samples
                started = any(moving)
                first_move = moving.index(True) if started else n // 2
                last_move = len(moving) - 1 - moving[::-1].index(True) if started else n // 2
                labels, parent_ids, anchor_ids = [], [], []
                for j in range(n + 1):
                    if j < first_move or (not started and j < n / 2):
                        labels.append(label_a)
                        parent_ids.append(pa.parent)
                        anchor_ids.append(pa.anchor)
                    elif moving[j] or j <= last_move:
                        labels.append("walking")
                        parent_ids.append(None)
                        anchor_ids.append(None)
                    else:
                        labels.append(label_b)
                        parent_ids.append(pb.parent)
                        anchor_ids.append(pb.anchor)
            entry = _Entry(poses, [True] * (n + 1), labels, parent_ids, anchor_ids)
            segment.tracks[node_id] = entry
            return entry

        w = _ease(np.arange(n + 1) / n)
        if pa.parent is None and pb.parent is None:
            poses = list(_blend(np.repeat(a[node_id][None], n + 1, 0), np.repeat(b[node_id][None], n + 1, 0), w))
            labels = [label_a if j < n / 2 else label_b for j in range(n + 1)]
            entry = _Entry(poses, [True] * (n + 1), labels, [None] * (n + 1), [None] * (n + 1))
            segment.tracks[node_id] = entry
            return entry

        def placed(placement: _Placement, frame_poses, own_pose) -> np.ndarray:
            """(n + 1, 5) world poses of the instance kept in this placement for the whole transition."""
            if placement.parent is None:
                return np.repeat(own_pose[None], n + 1, 0)
            parent = np.array(self._resolve(k, placement.parent, segment, own).poses)
            return compose_pose(parent, relative_pose(frame_poses[placement.parent], own_pose)[None])

        old = placed(pa, a, a[node_id])
        if pa.parent == pb.parent and pa.anchor == pb.anchor:
            # the same holder or surface at both ends: slide relative to it
            parent = np.array(self._resolve(k, pa.parent, segment, own).poses)
            rel = _blend(relative_pose(a[pa.parent], a[node_id])[None].repeat(n + 1, 0),
                         relative_pose(b[pb.parent], b[node_id])[None].repeat(n + 1, 0), w)
            poses = list(compose_pose(parent, rel))
            labels = [label_a if j < n / 2 else label_b for j in range(n + 1)]
            entry = _Entry(poses, [True] * (n + 1), labels, [pa.parent] * (n + 1), [pa.anchor] * (n + 1))
            segment.tracks[node_id] = entry
            return entry
        new = placed(pb, b, b[node_id])
        # passed over where the two placements come closest (the hand reaches the plate)
        gap = np.linalg.norm(old[:, :3] - new[:, :3], axis=1)
        g = min(self.grasp_frames, n)
        closest = int(np.argmin(gap))
        start = int(np.clip(closest - g // 2, 0, n - g))
        end = start + g
        weights = _ease((np.arange(n + 1) - start) / g)
        poses = list(_blend(old, new, weights))
        labels, parent_ids, anchor_ids = [], [], []
        for j in range(n + 1):
            if j <= start:
                labels.append(label_a)
                parent_ids.append(pa.parent)
                anchor_ids.append(pa.anchor)
            elif j >= end:
                labels.append(label_b)
                parent_ids.append(pb.parent)
                anchor_ids.append(pb.anchor)
            else:  # in passing from one to the other
                labels.append(label_b if pb.anchor == "hand" else label_a)
                parent_ids.append(None)
                anchor_ids.append(None)
        entry = _Entry(poses, [True] * (n + 1), labels, parent_ids, anchor_ids)
        segment.tracks[node_id] = entry
        return entry


@dataclass
class _Motion:
    poses: list[np.ndarray]  # from the start pose to the end pose, one per sample
    moving: list[bool]
    path: np.ndarray | None = None


@dataclass
class _Entry:
    poses: list[np.ndarray]  # samples 0..frames: sample 0 is keyframe k's pose, the last keyframe k + 1's
    visible: list[bool]
    labels: list[str]
    parents: list[str | None]
    anchors: list[str | None]


class _Segment:
    def __init__(self, frames: int):
        self.frames = frames
        self.tracks: dict[str, _Entry] = {}
