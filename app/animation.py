"""Animation between keyframes (section 6: "intermediate animation states are interpolated").

``animate(snippet, spec)`` turns an instantiated snippet (a pose per instance per keyframe) into an
:class:`Animation`: every instance sampled at ``fps`` over a timeline that holds each keyframe for
``hold`` seconds (the pose there is the keyframe's, exactly) and moves between them.

How the instances move between keyframe k and k + 1:

* A character whose placement changes (it is not seated on the same chair at both ends) **walks**:
  a shortest path on an occupancy grid of the room, around the furniture of the spec and the
  characters that stand still (Dijkstra; blocked cells are expensive rather than forbidden, so a walk
  that starts or ends close to furniture, or inside an inflated zone, still has a path and leaves it
  the shortest way). Each furniture band is inflated by the reach of the walker's bands that share its
  heights (the torso passes over a seat, the knees do not), a standing character by both torsos and
  ``clearance``, the room's walls by the walker's whole reach; each of these no further than the walk's own
  ends keep from it (each its own, as ``snippet check`` judges a walk against each pair: a waiter who ends
  his walk 4 cm inside a seated customer's torsos and clearance may come that close to that customer on the
  way, and no closer to a chair's back than his ends are). The clearance is kept where there is room for
  it: the walking cost has a second, far steeper tier where the body itself would overlap what the check
  measures (furniture, a torso), so that a way into a pocket (behind a barber chair, between its back and a
  seated customer) passes nearer the customer than the clearance before it goes into the chair; such a walk
  reports ``crowded``. The grid path is pulled straight
  wherever a straight segment costs no more, in all and at its worst, and goes no deeper into the
  furniture's room (the clearance included, and without it) than the stretch it replaces, measured at the
  segment's own points (each obstacle's
  distance field read between cell centres: the cell a point falls in is up to half a diagonal off, and
  a segment cutting a corner between two centres squeezed 1-2.5 cm into a counter); it is then walked at
  ``speed`` with a trapezoid speed profile (``accel``). The body first turns on the spot toward the way
  it walks (a turn of at least ``LONG_WAY`` the longer way round where the shorter would swing the body
  deeper into something than the turn's two poses are and the longer does better; where neither does and
  setting off turning as it goes keeps clearer, it does that, as one steps out of a corner), turns with the
  path (at most ``turn_rate``), turns toward the keyframe's body yaw over the
  last ``step`` metres and then into it; the head relaxes to the front while walking and turns into the
  keyframe's head yaw at the end. Near either end, where turning on the spot would swing a band held
  forward of the body's centre (the knees) deeper into furniture than the keyframe's pose has it, the
  body turns about that band instead, as one turns on one's feet (``PIVOT`` metres, fading out), unless
  that does worse: each band at its yaw against the furniture, the torso against the characters standing
  still (a waiter turning away from a seated guest does not swing his torso into the guest's). A
  character that only shifts a little (under ``step`` metres) turns on the spot into the keyframe's yaws
  and steps there, straight, unless that goes deeper into the furniture's room than where it starts and
  ends (``STEP_SQUEEZE``): then it walks the way round.
* **Walkers avoid each other** (prioritised planning in space-time). The walks and steps of a
  transition are planned one after another, the longest first (arrivals last, ties in instance order);
  each treats the sampled trajectories of those planned before it as moving obstacles whose torso
  circles it keeps ``clearance`` metres from (less only where both keyframes of the transition already
  put the two closer: then no closer than there), and goes round the places where those still to be
  planned stand when the transition starts. A walk whose trapezoid would come too close is timed again
  by a search over (sample, distance along its path, speed) within the speed and acceleration limits:
  it waits, slows down, stops and goes on, and arrives only where it can then stand for good; a step
  waits until it is clear. When waiting on its way is not enough (the way is taken for long, or
  someone stands on it), it also tries two detours, around the places where the others stand and also
  around where they walk, and takes whichever arrives first. Where none of these ways, however timed,
  keeps clear (or only one that squeezes past furniture), it **searches space and time together**: the
  cells of the walking grid it may be in at each step of ``SPACE_TIME_STEP`` samples (clear of the
  furniture and the characters standing still, no deeper than at its own ends near them; the clearance
  from each walker planned before it at those samples; round the places where those planned after it
  stand), grown by a step's walk each step, until it is at its pose where it may then stay. The way
  through those cells, with whatever it takes (stepping back into open floor while another comes,
  waiting in a side place, going round behind), is then timed as any other walk, or, where no timing
  within the acceleration limit keeps clear, walked as the search found it (at the walking speed at
  most, starting and stopping at once). A step (a short shift) that waiting cannot clear is searched
  the same way: it steps out of the way and back. A walk hemmed in by walkers still to be planned (round where they
  stand it would squeeze past furniture or them, or find no way at all) lets them go first and waits
  for them (once per pair: a chef boxed in at a counter by two others walks out once they have gone,
  as people do, rather than through the chopping board); where that leaves it no way either, it takes
  its own way past where they stand, and they, planned after it, step out of it. A walk that finds no
  way at all is moved to the front of the order once and the transition is planned again; one that
  still finds none (nor does the search: there is no way, as in a dead end one person wide) keeps what
  it can (the torsos touching, then less), and is reported.
* **People standing in the way make way.** Where a transition's walks could not keep clear, it is planned
  again with the characters on their feet who stand still within reach of such a walk (torsos, the
  clearance and a step) made short steps that start and end where they stand: planned after the walker,
  they step out of its way and come back (the space-time search above), as a chef at the pass steps back
  to let another into the corner behind. The plan with fewer problems is kept, the first one on a tie.
* A character that **gets out of bed** (lying on one in keyframe k, not in k + 1) first sits up and stands
  beside it, on the long side with room to stand nearest where it goes (``getting up``, ``BED_SECONDS``),
  while everyone else waits where keyframe k has them, and then walks from there: the walks are planned from
  beside the bed, round it. One that **gets into bed** walks to beside it and then lies down (``lying
  down``). ``Track.recline`` says how far its body is laid down at each sample (1 lying, 0 upright).
* Characters that **leave** (in keyframe k, not in k + 1) walk to the nearest point of the room's edge
  (nearest by walking; a spec declares no doors) and vanish there; characters that **arrive** appear
  at the edge point nearest their pose (by walking), as late as lets them arrive soonest, and walk in.
  Items held (or worn) by them come and go with them. Presence is ``Track.visible`` per sample, as
  every consumer (pictures, GIF, page, glTF) reads it.
* Attached instances (section 6.1.3: a sitter on its seat, an item in a hand, an item ``above`` a
  surface) keep their pose relative to the parent and follow the parent's motion. An item that changes
  parent (picked up, put down, handed over) follows the old placement, then the new one, and is passed
  over during ``grasp`` seconds around the moment the two placements are closest (a waiter picking a
  plate up from the table he stands at takes it at once; putting one down happens on arrival).
* Everything else (furniture, loose items) eases from one pose to the next.
* The transition lasts as long as its longest walk or turn, waits included (at least
  ``min_transition`` seconds). A walk is never cut short and nobody is teleported: what the keyframes
  show is what the animation reaches, at every keyframe exactly, so a walk that needs longer (a long
  way, a wait) makes its transition longer.
* Any other instance added in keyframe k + 1 appears when k + 1 is reached; one removed disappears when
  the transition from k starts.

What a walk could not do is reported in ``Animation.problems`` (:class:`WalkProblem`: the character,
the transition, the kind, why, when, who else), for the run's report to show, instead of hidden:
``blocked`` when no way to its pose (or out of the room, or in) keeps out of the furniture and the
characters standing still — it squeezes through where that hurts least, and the problem says by how
much and past what; ``crowded`` when it could not keep the clearance from another walker — how close
they come, and when — or from a character standing still (by how much, and whose).

Each instance gets a symbolic animation label per sample: the keyframe's self statuses (the most
specific one: ``eating`` over ``sitting``), ``walking`` while a character walks (waits on the way
included), ``getting up`` / ``lying down`` (and ``standing`` beside the bed between that and the walk),
otherwise ``sitting`` (on a seat) / ``lying`` (in bed) / ``standing`` for characters and ``held`` / ``idle`` for
objects, ``absent`` while not there.

Deterministic: no randomness, no clocks, and every choice (order, ties) is by instance order and index,
so the same snippet and parameters give the same samples, bit for bit.

Yaws in the tracks lie in (-π, π]: compare them with wrapped differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from constraints import geometry as geo
from constraints.compiler import compile_constraints
from dsl.geometry import Room, chord, outline_points
from dsl.spec import LIE, WALKING_CLEARANCE, Category, Spec
from snippet.errors import UserError
from snippet.model import CHARACTER, OBJECT, POSTURES, Snippet, shortest_turn, wrap_angle
from snippet.state import HEAD, YAW, X, Y, Z, pose_row

MIN_SPEED = 1e-4  # metres per sample below which a character counts as standing still
DEFAULT_CLEARANCE = WALKING_CLEARANCE  # metres between two characters' torsos that walkers keep (dsl.spec's)
LONG_WAY = math.pi / 2  # radians: a turn on the spot this large may go the other way round where that keeps clear
WALK_OUT = 2  # the way round of a walk that sets off without turning on the spot (_Animator._way)
PIVOT = 0.3  # metres from a walk's end within which it turns about its knees where turning on the spot hits furniture
VERTICAL_CONTACT = 1e-3  # bands meeting over less height than this only touch
PATIENCE = 1.0  # seconds of waiting on the shortest path accepted before detours are tried
DWELL = 0.5  # seconds a walker stands in one place before others plan around that place
DETOUR_COST = 3.0  # extra cost per metre of walking where another walker walks
BED_SECONDS = 1.5  # a character takes this long to get up out of bed, or to lie down in it
ROOM_TO_STAND = 0.1  # metres of room around a body beside a bed for it to stand up there (or lie down from)
STEP_SQUEEZE = 1e-3  # how much deeper than at its ends a short shift may go into furniture's room (m) and stay a step
NEAR = 0.1  # metres beyond which _Animator._clear_at reads no obstacle (nothing is near)
SPACE_TIME_STEP = 2  # samples per step of the space-time search (the fallback when no timed way keeps clear)
WIDEN_STEP = 0.02  # metres between the samples of a squeezed stretch of way moved into its gap's widest line
WIDEN_OFFSETS = 9  # offsets tried each way, within half a grid cell, per sample (_Animator._widen)
WIDEN_PULL = 0.05  # metres of slack a sample gives up per metre it moves off the grid's way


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
    # (T,) how far a character's body is laid down: 1 lying in bed (anchor ``lie``), 0 upright, between while it
    # gets up or lies down; None for an instance that never lies
    recline: np.ndarray | None = None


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
class WalkProblem:
    """Something a walk between keyframes ``transition`` and ``transition + 1`` (0-based) could not do.

    ``kind`` is ``blocked`` (no way keeps out of the furniture and the characters standing still: it
    squeezes through) or ``crowded`` (it could not keep the clearance from the walkers in ``others``, or
    from a character standing still where there was room only for the bodies);
    ``why`` says it in words, with sizes; ``time`` is the animation time (seconds) where it is worst.

    >>> print(WalkProblem("waiter-2", 3, "crowded", "comes within 0.31 m of customer-1", 12.5, ("customer-1",)))
    waiter-2, keyframe 4 → 5, t = 12.50 s: comes within 0.31 m of customer-1
    """

    character: str
    transition: int
    kind: str  # "blocked" | "crowded"
    why: str
    time: float | None = None
    others: tuple[str, ...] = ()

    def __str__(self) -> str:
        when = "" if self.time is None else f", t = {self.time:.2f} s"
        return f"{self.character}, keyframe {self.transition + 1} → {self.transition + 2}{when}: {self.why}"

    def to_dict(self) -> dict:
        return {"character": self.character, "transition": self.transition, "kind": self.kind, "why": self.why,
                "time": None if self.time is None else round(float(self.time), 6), "others": list(self.others)}


@dataclass(frozen=True)
class Animation:
    """Sampled tracks of every instance of a snippet, with the times its keyframes are shown.

    ``keyframe_times[k]`` is the first sample of keyframe k's hold (``keyframe_frames[k]`` its index):
    from there for ``hold`` seconds every pose equals keyframe k's pose. ``problems`` lists what the
    walks could not do (in transition, time and character order); ``clearance`` is the distance the
    walkers kept between torsos.
    """

    times: np.ndarray  # (T,) seconds, increasing
    keyframe_times: np.ndarray  # (K,)
    tracks: dict[str, Track]
    fps: float
    keyframe_frames: np.ndarray = None  # (K,) sample index of each keyframe
    hold_frames: int = 1  # samples each keyframe is held
    problems: tuple[WalkProblem, ...] = ()
    clearance: float = DEFAULT_CLEARANCE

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
            min_transition: float = 0.5, resolution: float = 0.05, clearance: float | None = None) -> Animation:
    """Interpolate an instantiated snippet into an animation (deterministic: no randomness).

    Parameters
    ----------
    snippet : an instantiated :class:`~snippet.model.Snippet` (with ``poses``).
    spec : the checked venue spec whose geometry (footprints, bands, anchors) and attachments apply.
    fps : samples per second.
    hold : seconds each keyframe is held still.
    speed, accel : walking speed (m/s) and acceleration (m/s²).
    turn_rate : the fastest a body or head turns (rad/s): no sample turns a character by more than
        ``turn_rate / fps``.
    step : a character moving less than this (metres) steps over without turning to walk.
    grasp : seconds an item takes to pass from one holder / surface to the next.
    min_transition : the shortest transition (seconds).
    resolution : cell size of the walking grid (metres).
    clearance : metres kept between two characters' torso circles while one of them walks (None: the
        spec's ``walking: clearance``, 5 cm when it sets none).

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
    clearance = spec.walking_clearance if clearance is None else float(clearance)
    if not clearance >= 0:
        raise ValueError(f"clearance must be a distance in metres, not negative: {clearance!r}")
    compiled = compile_constraints(spec, snippet.keyframes)
    return _Animator(snippet, spec, compiled, fps=fps, hold=hold, speed=speed, accel=accel, turn_rate=turn_rate,
                     step=step, grasp=grasp, min_transition=min_transition, resolution=resolution,
                     clearance=clearance).run()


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


def _approach(current: float, target: float, limit: float, circular: bool, way: int = 0) -> float:
    """One rate-limited step from ``current`` toward ``target`` (exactly ``target`` once within reach); an angle
    (``circular``) the shorter way round, or with ``way`` (+1 anticlockwise, -1 clockwise) that way where the
    turn left is at least ``LONG_WAY`` (a walker turning away from a chair beside it)."""
    diff = wrap_angle(target - current) if circular else target - current
    if way and diff * way < 0 and abs(diff) >= LONG_WAY:
        diff += way * 2 * math.pi
    if abs(diff) <= limit:
        return target
    return current + math.copysign(limit, diff)




# -- walking -------------------------------------------------------------------------------------------------


class _Grid:
    """Cell centres of the room at a resolution, and the 8-neighbour steps between them (a CSR layout,
    built once: only the weights change from one walk to the next)."""

    def __init__(self, room: tuple[float, float], resolution: float, shape: Room | None = None):
        """``room``: the size of the rectangle centred on the origin; with ``shape``, a room of its own outline,
        the grid covers the outline's bounding box and its cells outside the outline are behind the walls (a
        negative distance to them: no walker's reach fits there)."""
        self.hx, self.hy = room[0] / 2, room[1] / 2
        self.x0, self.y0 = -self.hx, -self.hy  # the grid's lower corner
        self.outline = None
        if shape is not None and shape.shaped:
            self.x0, self.y0, x1, y1 = shape.bounds
            self.hx, self.hy = (x1 - self.x0) / 2, (y1 - self.y0) / 2
            self.outline = np.asarray(shape.outline(), dtype=float)
        self.nx = max(2, int(math.ceil(room[0] / resolution)))
        self.ny = max(2, int(math.ceil(room[1] / resolution)))
        self.rx, self.ry = room[0] / self.nx, room[1] / self.ny
        xs = self.x0 + self.rx * (np.arange(self.nx) + 0.5)
        ys = self.y0 + self.ry * (np.arange(self.ny) + 0.5)
        self.gx, self.gy = np.meshgrid(xs, ys)  # (ny, nx)
        self.walls = self.wall_distance(self.gx, self.gy)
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
        sources, targets, lengths = np.concatenate(sources), np.concatenate(targets), np.concatenate(lengths)
        order = np.lexsort((targets, sources))
        self.sources, self.targets, self.lengths = sources[order], targets[order], lengths[order]
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(self.sources, minlength=self.nx * self.ny))])

    def wall_distance(self, x, y):
        """How far points are inside the room from its walls (negative outside; the doors are walls here):
        the rectangle's nearest side, or an outline's nearest edge.

        >>> from dsl.geometry import Room
        >>> l_room = Room((4.0, 4.0), corners=((-2, -2), (2, -2), (2, 0), (0, 0), (0, 2), (-2, 2)))
        >>> grid = _Grid((4.0, 4.0), 0.5, l_room)
        >>> grid.wall_distance(np.array([-1.0, 1.0, 1.0]), np.array([-1.0, -1.0, 1.0])).tolist()
        [1.0, 1.0, -1.0]
        """
        if self.outline is None:
            return np.minimum(self.hx - np.abs(x), self.hy - np.abs(y))
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        gap = np.full(np.broadcast(x, y).shape, np.inf)
        inside = np.zeros(gap.shape, dtype=bool)
        for (ax, ay), (bx, by) in zip(self.outline.tolist(), np.roll(self.outline, -1, axis=0).tolist(), strict=True):
            ex, ey = bx - ax, by - ay
            t = np.clip(((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
            np.minimum(gap, np.hypot(x - ax - t * ex, y - ay - t * ey), out=gap)
            if ay != by:
                inside ^= ((ay > y) != (by > y)) & (x < ax + (y - ay) * ex / ey)
        return np.where(inside, gap, -gap)

    def cell(self, x: float, y: float) -> tuple[int, int]:
        i = int(np.clip(math.floor((y - self.y0) / self.ry), 0, self.ny - 1))
        j = int(np.clip(math.floor((x - self.x0) / self.rx), 0, self.nx - 1))
        return i, j

    def cells(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i = np.clip(np.floor((y - self.y0) / self.ry).astype(int), 0, self.ny - 1)
        j = np.clip(np.floor((x - self.x0) / self.rx).astype(int), 0, self.nx - 1)
        return i, j

    def sample(self, field: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``field`` (a value per cell centre) at the points ``(x, y)``, interpolated bilinearly between the
        four nearest centres (held flat beyond the outer ones). A distance field read at the cell a point
        falls in is off by up to half a cell's diagonal; read this way it is off by far less, so a straight
        segment that passes a corner between two cell centres is seen as close as it comes.

        >>> grid = _Grid((1.0, 1.0), 0.1)
        >>> east = 0.5 - grid.gx  # the distance from the east wall
        >>> x, y = np.array([0.31, 0.39, 0.44]), np.zeros(3)
        >>> grid.sample(east, x, y).round(3).tolist(), east[grid.cells(x, y)].round(3).tolist()
        ([0.19, 0.11, 0.06], [0.15, 0.15, 0.05])
        """
        fx = np.clip((np.asarray(x, dtype=float) - self.x0) / self.rx - 0.5, 0.0, self.nx - 1.0)
        fy = np.clip((np.asarray(y, dtype=float) - self.y0) / self.ry - 0.5, 0.0, self.ny - 1.0)
        j0 = np.minimum(np.floor(fx).astype(int), self.nx - 2)
        i0 = np.minimum(np.floor(fy).astype(int), self.ny - 2)
        wx, wy = fx - j0, fy - i0
        top = field[i0, j0] * (1 - wx) + field[i0, j0 + 1] * wx
        bottom = field[i0 + 1, j0] * (1 - wx) + field[i0 + 1, j0 + 1] * wx
        return top * (1 - wy) + bottom * wy

    def centre(self, flat: int) -> np.ndarray:
        i, j = divmod(int(flat), self.nx)
        return np.array([self.gx[i, j], self.gy[i, j]])

    def dijkstra(self, cost: np.ndarray, source: int, limit: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Cheapest walks from ``source`` (a flat cell index) over a cost field: (costs, predecessors);
        cells dearer than ``limit`` are left unreached (inf)."""
        flat = cost.ravel()
        weights = self.lengths * 0.5 * (flat[self.sources] + flat[self.targets])
        n = self.nx * self.ny
        graph = csr_matrix((weights, self.targets, self.indptr), shape=(n, n))
        return dijkstra(graph, directed=True, indices=source, return_predecessors=True, limit=limit)

    def distances(self, cost: np.ndarray, sources: np.ndarray) -> np.ndarray:
        """The cost of the cheapest walk from the nearest of ``sources`` (flat cell indices) to every cell."""
        flat = cost.ravel()
        weights = self.lengths * 0.5 * (flat[self.sources] + flat[self.targets])
        n = self.nx * self.ny
        graph = csr_matrix((weights, self.targets, self.indptr), shape=(n, n))
        return dijkstra(graph, directed=True, indices=np.asarray(sources, dtype=int), min_only=True)


def walking_cost(clearance: np.ndarray, radius: float, margin: float = 0.1, hard: np.ndarray | None = None
                 ) -> np.ndarray:
    """Cost per metre of walking through a place ``clearance`` metres from the nearest obstacle.

    1 in the open; up to 5 within ``margin`` of the inflated obstacles (paths keep a little off the
    furniture); from 200 upwards where the walker's body would overlap an obstacle, growing with the
    depth so that a walk starting inside leaves the shortest way. (The animation passes a field of
    slack, the clearance already less the reach, with ``radius`` 0.) ``hard``, a second such field of
    slack (already less its reach), says where the body would overlap what ``snippet check`` measures (the
    clearance between characters is kept where there is room, not measured): 2,000 more there, and ten
    times as steep, so that a walk squeezes past a standing character's clearance before it goes into a
    chair.

    >>> walking_cost(np.array([1.0, 0.3, 0.25, 0.1, 0.0]), 0.25).round(2).tolist()
    [1.0, 3.0, 5.0, 350.0, 450.0]
    >>> walking_cost(np.array([-0.04, -0.01]), 0.0, hard=np.array([0.01, -0.01])).round(2).tolist()
    [240.0, 2310.0]
    """
    clearance = np.asarray(clearance, float)
    near = 1.0 + 4.0 * np.clip((radius + margin - clearance) / margin, 0.0, 1.0)
    cost = np.where(clearance < radius, 200.0 + 1000.0 * (radius - clearance), near)
    if hard is not None:
        hard = np.asarray(hard, float)
        cost = cost + np.where(hard < radius, 2000.0 + 10000.0 * (radius - hard), 0.0)
    return cost


def _holding_circle(fp) -> tuple[float, float, float]:
    """(x, y, radius): a circle in the body's frame that holds a band's footprint: the circle itself, or round a
    box's or polygon's centroid through its farthest corner."""
    if fp.shape == "circle":
        return (*fp.offset, fp.radius)
    cx, cy = fp.centroid()
    return cx, cy, max(math.hypot(px - cx, py - cy) for px, py in fp.polygon())


@dataclass(frozen=True)
class _Body:
    """What of a character's body meets what while it walks: per band its height range and its reach
    (the radius around the position that holds it, whatever the body's yaw), the whole body's reach,
    and its torso circle's reach (the torso band, else the widest, as ``app.check`` measures it)."""

    reach: float
    bands: tuple[tuple[float, float, float], ...]  # (low, high, reach)
    torso: float
    # per band (low, high, x, y, radius): a circle round (x, y) in the body's frame that holds the band
    circles: tuple[tuple[float, float, float, float, float], ...] = ()

    @classmethod
    def of(cls, category: Category) -> _Body:
        bands = tuple((b.low, b.high, b.footprint.bounding_radius()) for b in category.bands)
        circles = tuple((b.low, b.high, *_holding_circle(b.footprint)) for b in category.bands)
        named = [b for b in category.bands if b.name == "torso"]
        band = named[0] if named else max(category.bands, key=lambda b: b.footprint.bounding_radius())
        cx, cy, radius = _holding_circle(band.footprint)
        return cls(max(r for *_, r in bands), bands, math.hypot(cx, cy) + radius, circles)

    def reach_between(self, low: float, high: float) -> float | None:
        """The reach of the bands that share more than a touch of height with ``[low, high]`` (heights
        relative to the walker's base), None when none does.

        >>> body = _Body(0.29, ((0.0, 0.6, 0.29), (0.6, 1.45, 0.2)), 0.2)
        >>> body.reach_between(0.0, 0.47), body.reach_between(0.7, 0.75), body.reach_between(1.5, 2.0)
        (0.29, 0.2, None)
        """
        best = None
        for lo, hi, reach in self.bands:
            if min(hi, high) - max(lo, low) > VERTICAL_CONTACT:
                best = reach if best is None else max(best, reach)
        return best


@dataclass
class _Obstacle:
    """A still obstacle of a transition: a furniture band (``field`` the signed distance to its posed
    footprint, negative inside; ``low``/``high`` its world heights) or a standing character (``field``
    the distance to its position, ``torso`` its torso's reach)."""

    node_id: str
    field: np.ndarray
    low: float = 0.0
    high: float = 0.0
    torso: float | None = None


@dataclass
class _Route:
    """A walk's way: a polyline from ``start`` to ``end`` (pose rows; an arrival's start and a leaver's
    end are the edge points the route chose)."""

    points: np.ndarray  # (M >= 2, 2)
    start: np.ndarray
    end: np.ndarray

    def __post_init__(self):
        self.cumulative = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.points, axis=0).T))])
        self.length = float(self.cumulative[-1])
        self.ways: dict[str, int] = {}  # the way round it turns at its start and its end: _Animator._way

    def at(self, s):
        """Points ``s`` metres along (a float gives one point (2,), an array (n, 2))."""
        x = np.interp(s, self.cumulative, self.points[:, 0])
        y = np.interp(s, self.cumulative, self.points[:, 1])
        return np.array([x, y]) if np.ndim(s) == 0 else np.column_stack([x, y])

    def heading(self, s: float) -> float:
        here = self.at(s)
        ahead = self.at(min(s + 0.4, self.length))
        if np.hypot(*(ahead - here)) < 1e-6:
            ahead, here = self.points[-1], self.points[-2]
        return math.atan2(ahead[1] - here[1], ahead[0] - here[0])


@dataclass
class _Job:
    """One character to walk in a transition: ``walk`` (in both keyframes), ``exit`` or ``enter``."""

    node_id: str
    mode: str
    start: np.ndarray | None  # keyframe k's pose (None for an arrival)
    end: np.ndarray | None  # keyframe k + 1's pose (None for a leaver)
    body: _Body
    exclude: frozenset[str]
    index: int
    slack: np.ndarray | None = None
    hard: np.ndarray | None = None  # the slack with the hard margins (what the check measures)
    cost: np.ndarray | None = None
    route: _Route | None = None
    nominal: tuple[np.ndarray, int] | None = None  # the trapezoid: distance per sample, samples of turning
    obstacles: list[_Obstacle] = field(default_factory=list)
    # (obstacle, margin, hard margin, floor) per obstacle it keeps from, and the walls' floor: _Animator._keep
    keep: list[tuple[_Obstacle, float, float, float]] = field(default_factory=list)
    wall_floor: float = 0.0

    @property
    def z(self) -> float:
        return float((self.start if self.start is not None else self.end)[Z])


@dataclass
class _Mover:
    """A planned motion as an obstacle to those planned after it: per sample from the transition's start;
    after its last sample it stays where it ended (``stays``) or is gone."""

    node_id: str
    positions: np.ndarray  # (n, 2)
    visible: np.ndarray  # (n,) bool
    stays: bool
    torso: float
    start: np.ndarray | None  # where keyframe k has it (None: not in keyframe k)
    end: np.ndarray | None  # where keyframe k + 1 has it

    def extended(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        m = len(self.positions)
        if n <= m:
            return self.positions[:n], self.visible[:n]
        return (np.concatenate([self.positions, np.repeat(self.positions[-1:], n - m, axis=0)]),
                np.concatenate([self.visible, np.full(n - m, self.stays)]))


def _closest(positions: np.ndarray, visible: np.ndarray, stays: bool, other: _Mover) -> tuple[float, int]:
    """The least distance between a motion and a mover over the samples where both are there, and its
    sample (inf, -1 when they never are there together)."""
    me = _Mover("", positions, visible, stays, 0.0, None, None)
    n = max(len(positions), len(other.positions)) + 1
    p, pv = me.extended(n)
    q, qv = other.extended(n)
    distance = np.where(pv & qv, np.hypot(*(p - q).T), np.inf)
    worst = int(np.argmin(distance))
    return float(distance[worst]), (worst if np.isfinite(distance[worst]) else -1)


def _schedule(free: np.ndarray, static: np.ndarray, levels: int, start: int, *, park: bool, flexible: bool,
              horizon: int) -> tuple[np.ndarray, int] | None:
    """The earliest timing of a walk along a fixed path, in space-time (a breadth-first search over
    (sample, distance along the path, speed)).

    The path is cut into units; the walker moves ``v`` units a sample, ``v`` in 0..``levels`` and
    changing by at most one a sample (the speed and acceleration limits). ``free[t, s]`` says whether
    it may be at unit ``s`` at sample ``t`` (t up to ``len(free) - 1``; ``static`` from then on). It
    stands at unit 0 until sample ``start`` (there it must be free), or, ``flexible`` (an arrival, not
    there before), may first be there at any sample from ``start``. It must stop at the last unit at a
    sample from which, if ``park``, it may stay there for good. Returns (the unit per sample from the
    first sample it is there to its arrival, that first sample), or None when no timing up to
    ``horizon`` works.

    Among the earliest timings it keeps its speed where it can, and waits as late as it can.

    >>> free = np.ones((30, 21), dtype=bool)
    >>> free[5:15, 8:13] = False  # someone crosses the middle of the path from sample 5 to 14
    >>> units, first = _schedule(free, free[-1], 2, 0, park=True, flexible=False, horizon=100)
    >>> units.tolist()  # it waits, then passes behind at full speed
    [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 20, 20]
    >>> units, first = _schedule(free, free[-1], 2, 0, park=True, flexible=True, horizon=100)
    >>> first, units.tolist()  # an arrival comes in later instead
    (10, [0, 1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 20, 20])
    >>> _schedule(free, np.zeros(21, dtype=bool), 2, 0, park=True, flexible=False, horizon=100) is None
    True
    """
    last = free.shape[0] - 1
    S = free.shape[1] - 1
    V = levels

    def row(t: int) -> np.ndarray:
        return free[t] if t <= last else static

    if not flexible and not all(row(t)[0] for t in range(start + 1)):
        return None
    if park:
        if not static[S]:
            return None
        ok = np.logical_and.accumulate(free[::-1, S])[::-1] & static[S]  # the end is free from t on
    reach = np.zeros((V + 1, S + 1), dtype=bool)
    reach[0, 0] = row(start)[0]
    history = [reach]
    t = start
    top = min(V, S)
    while True:
        if reach[0, S] and (not park or t > last or ok[t]):
            break
        if t >= horizon:
            return None
        choice = reach.copy()  # the speeds it may take next: the same, one more or one less
        choice[1:] |= reach[:-1]
        choice[:-1] |= reach[1:]
        nxt = np.zeros_like(reach)
        nxt[0] = choice[0]
        for v in range(1, top + 1):
            nxt[v, v:] = choice[v, :S + 1 - v]
        nxt &= row(t + 1)
        if flexible:
            nxt[0, 0] |= row(t + 1)[0]
        t += 1
        if t > last + 1 and np.array_equal(nxt, reach):
            return None  # the world stands still and so does every reachable state: never
        reach = nxt
        history.append(reach)
        if not flexible and not reach.any():
            return None
    units = [S]
    s, v = S, 0
    i = len(history) - 1
    while i > 0 and not (flexible and s == 0 and v == 0):
        previous = history[i - 1]
        sp = s - v
        for vp in (v, v + 1, v - 1):
            if 0 <= vp <= V and previous[vp, sp]:
                break
        else:  # pragma: no cover - every reachable state has a predecessor
            raise AssertionError("a reachable state without a predecessor")
        s, v = sp, vp
        units.append(s)
        i -= 1
    units.reverse()
    return np.array(units, dtype=int), start + i


def _dilate(mask: np.ndarray, offsets: np.ndarray, moves: np.ndarray) -> np.ndarray:
    """The cells one step of ``offsets`` (rows (di, dj)) away from a cell of ``mask`` where ``moves[o]``
    lets a step of offset o start (the cells of ``mask`` with (0, 0) among them); nothing from beyond the
    grid's edge."""
    out = np.zeros_like(mask)
    ny, nx = mask.shape
    for (di, dj), allowed in zip(offsets, moves, strict=True):
        source = (slice(max(-di, 0), ny - max(di, 0)), slice(max(-dj, 0), nx - max(dj, 0)))
        out[max(di, 0):ny + min(di, 0), max(dj, 0):nx + min(dj, 0)] |= mask[source] & allowed[source]
    return out


def _moves(static: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Per offset (di, dj), the cells from which a straight step by it crosses only cells of ``static``
    (the cells its line passes through, at both where it runs along a cell boundary).

    >>> static = np.ones((3, 4), dtype=bool)
    >>> static[1, 1] = False
    >>> _moves(static, np.array([(0, 2), (2, 2)]))[:, 0].astype(int).tolist()  # from the top row
    [[1, 1, 0, 0], [0, 0, 0, 0]]
    """
    ny, nx = static.shape
    out = np.ones((len(offsets),) + static.shape, dtype=bool)
    for n, (di, dj) in enumerate(offsets):
        length = max(abs(int(di)), abs(int(dj)), 1)
        crossed = set()
        for w in np.linspace(0.0, 1.0, 4 * length + 1):
            for ri in {math.floor(w * di + 0.5), math.ceil(w * di - 0.5)}:
                for rj in {math.floor(w * dj + 0.5), math.ceil(w * dj - 0.5)}:
                    crossed.add((ri, rj))
        for ri, rj in sorted(crossed):
            shifted = np.zeros_like(static)
            shifted[max(-ri, 0):ny - max(ri, 0), max(-rj, 0):nx - max(rj, 0)] = \
                static[max(ri, 0):ny + min(ri, 0), max(rj, 0):nx + min(rj, 0)]
            out[n] &= shifted
    return out


def _earliest_path(free: np.ndarray, after: np.ndarray, start: int | None, sources: np.ndarray | None,
                   goal: np.ndarray, offsets: np.ndarray, moves: np.ndarray, rank: np.ndarray, *, park: bool,
                   hold: int, horizon: int) -> tuple[np.ndarray, int] | None:
    """The earliest way to a goal over the cells of a grid in space-time (a breadth-first search over
    (step, cell): the cells reachable at each step, grown by one step of ``offsets`` and cut to where it
    may be).

    ``free[τ]`` (a (ny, nx) mask) says where the walker may be at step τ, for τ up to ``len(free) - 1``;
    ``after`` from then on. It is in cell ``start`` (a flat index) at step 0, wherever that is, and stays
    there for ``hold`` steps; with ``start`` None (an arrival, not there before) it may first be in any
    free cell of ``sources`` at any step. A step moves it by one row of ``offsets`` ((di, dj), (0, 0)
    among them: it may stand), from the cells where ``moves`` (one mask per offset) lets it. It must
    reach a cell of ``goal`` (the one of least ``rank`` when several are reached at once), at a step from
    which, if ``park``, it may stay there for good. Returns (the flat cell per step from the first step it
    is there to its arrival, that first step), or None when no way up to step ``horizon`` exists.

    Back from the goal it stays where it is when it could have been there a step earlier, and otherwise
    comes from the cell of least ``rank`` (ties: the lowest index): it gets everywhere as early as it can
    and waits where it must, as late as it can.

    >>> free = np.ones((12, 3, 7), dtype=bool)
    >>> free[:, 1:, 3] = False  # a wall with a gap at the top row ...
    >>> free[2:8, 0, 3] = False  # ... closed from step 2 to 7
    >>> offsets = np.array([(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)])
    >>> rank = np.abs(np.arange(7) - 0.0)[None].repeat(3, 0)  # the distance from the left edge
    >>> goal = np.zeros((3, 7), dtype=bool)
    >>> goal[2, 6] = True
    >>> moves = np.ones((9, 3, 7), dtype=bool)
    >>> cells, first = _earliest_path(free, free[-1], 14, None, goal, offsets, moves, rank, park=True, hold=0,
    ...                               horizon=50)
    >>> first, [divmod(int(c), 7) for c in cells]  # up to the gap, waits there until it opens, then on
    (0, [(2, 0), (1, 1), (0, 2), (0, 2), (0, 2), (0, 2), (0, 2), (0, 2), (0, 3), (0, 4), (1, 5), (2, 6)])
    >>> free[:, 0, 3] = False  # the gap closed for good: no way
    >>> _earliest_path(free, free[-1], 14, None, goal, offsets, moves, rank, park=True, hold=0, horizon=50) is None
    True
    """
    last = free.shape[0] - 1
    ny, nx = free.shape[1:]

    def row(t: int) -> np.ndarray:
        return free[t] if t <= last else after

    targets = np.flatnonzero(goal)
    if park:
        # ok[t, g]: goal cell g is free from step t on, for good
        ok = np.logical_and.accumulate(free[::-1].reshape(last + 1, -1)[:, targets], axis=0)[::-1] & \
            after.ravel()[targets]
    reach = np.zeros((ny, nx), dtype=bool)
    if start is not None:
        reach.flat[start] = True  # where it is at the start, whatever is there
    else:
        reach = sources & row(0)
    history = [reach]
    t = 0
    while True:
        arrived = reach.ravel()[targets]
        if park:
            arrived = arrived & (ok[t] if t <= last else after.ravel()[targets])
        if arrived.any():
            break
        if t >= horizon:
            return None
        nxt = (reach if t < hold else _dilate(reach, offsets, moves)) & row(t + 1)
        if sources is not None:
            nxt |= sources & row(t + 1)
        t += 1
        if t > last + 1 and np.array_equal(nxt, reach):
            return None  # the world stands still and so does every reachable cell: never
        if not nxt.any() and sources is None:
            return None
        reach = nxt
        history.append(reach)
    candidates = targets[arrived]
    cell = int(candidates[np.lexsort((candidates, rank.ravel()[candidates]))[0]])
    cells = [cell]
    while t > 0:
        if sources is not None and sources.flat[cell] and row(t).flat[cell]:
            break  # it comes in here
        previous = history[t - 1]
        if not previous.flat[cell]:
            i, j = divmod(cell, nx)
            pi, pj = i - offsets[:, 0], j - offsets[:, 1]
            inside = np.flatnonzero((pi >= 0) & (pi < ny) & (pj >= 0) & (pj < nx))
            pi, pj = pi[inside], pj[inside]
            keep = previous[pi, pj] & moves[inside, pi, pj]
            flat = pi[keep] * nx + pj[keep]
            if not len(flat):  # pragma: no cover - every reachable cell has a predecessor
                raise AssertionError("a reachable cell without a predecessor")
            cell = int(flat[np.lexsort((flat, rank.ravel()[flat]))[0]])
        cells.append(cell)
        t -= 1
    cells.reverse()
    return np.array(cells, dtype=int), t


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


# -- the animator ----------------------------------------------------------------------------------------------


@dataclass
class _Placement:
    parent: str | None = None
    anchor: str | None = None


@dataclass
class _Plan:
    motion: _Motion
    mover: _Mover
    problems: list[tuple[str, str, str, int, tuple[str, ...]]]  # (character, kind, why, sample, others)


class _Animator:
    def __init__(self, snippet: Snippet, spec: Spec, compiled, *, fps, hold, speed, accel, turn_rate, step, grasp,
                 min_transition, resolution, clearance=DEFAULT_CLEARANCE):
        self.snippet = snippet
        self.spec = spec
        self.fps = float(fps)
        self.hold_frames = max(1, int(round(hold * fps)))
        self.speed, self.accel = speed, accel
        self.turn_step = turn_rate / fps  # radians per sample
        self.step = step
        self.grasp_frames = max(1, int(round(grasp * fps)))
        self.min_frames = max(1, int(round(min_transition * fps)))
        self.bed_frames = max(2, int(round(BED_SECONDS * fps)))  # getting up, or lying down
        self.clearance = clearance
        # the timing search's speeds: 0..levels units a sample, one level more or less a sample at most
        self.levels = max(1, int(math.ceil(speed * self.fps / accel - 1e-9)))
        self.unit = speed / (self.fps * self.levels)  # metres; a level a sample is then at most ``accel``
        self.ids = list(compiled.instances)
        self.categories: dict[str, Category] = dict(zip(compiled.instances, compiled.categories, strict=True))
        self.poses = [{i: pose_row(p) for i, p in frame.items()} for frame in snippet.poses]
        for k, frame in enumerate(snippet.keyframes):
            missing = [n.id for n in frame.nodes if n.id not in self.poses[k]]
            if missing:
                raise UserError(f"$.poses[{k}]: no pose for {', '.join(missing)} (every node of a keyframe needs one)")
        self.placements = self._placements(compiled)
        self.grid = _Grid(spec.room_size, resolution, spec.room)
        # the doors, where leavers go out and arrivals come in: (centre x, centre y, half width)
        self.doors = [(door.at[0], door.at[1], door.width / 2) for door in spec.room.doors]
        self.bodies: dict[str, _Body] = {}
        self.fields: dict[tuple, np.ndarray] = {}  # distance fields of posed bands, by instance, band and pose


    # -- who hangs on whom --------------------------------------------------------------------------------

    def _placements(self, compiled) -> list[dict[str, _Placement]]:
        out = [{n.id: _Placement() for n in frame.nodes} for frame in self.snippet.keyframes]
        for a in compiled.attachments:
            out[a.frame][a.child] = _Placement(a.parent, a.anchor)
        # a loose item above the floor rests on a top, a furniture's or an item's (the solver binds it to one,
        # section 6.2.1, but the snippet file does not say which): find it, so that it rides along
        for k, frame in enumerate(self.snippet.keyframes):
            for node in frame.nodes:
                category = self.categories[node.id]
                if category.kind != "item" or out[k][node.id].parent is not None:
                    continue
                pose = self.poses[k][node.id]
                if pose[Z] <= 1e-3:
                    continue
                support = self._support(k, pose, node.id)
                if support is not None:
                    out[k][node.id] = _Placement(support, "surface")
        return out

    def _support(self, k: int, pose: np.ndarray, node_id: str | None = None) -> str | None:
        """The instance whose top a loose item at ``pose`` lies on: the first furniture top under it within 2 cm of
        its base, unless an item's top under it is nearer its base (food on a plate, 2 cm above the table the plate
        stands on; an item's top lies above the item's base, so that two items never lie on each other)."""
        def under(kind: str):  # (instance, height gap) of each top of that kind under the item, in node order
            for other in self.snippet.keyframes[k].nodes:
                category = self.categories[other.id]
                if category.kind != kind or other.id == node_id:
                    continue
                base = self.poses[k][other.id]
                for top in category.tops.values():
                    gap = abs(base[Z] + top.height - pose[Z])
                    if gap > 0.02 or kind == "item" and top.height <= 1e-6:
                        continue
                    shape = geo.pose_shape(geo.LocalShape.from_footprint(top.footprint), base)
                    # one-element arrays: the polygon distance works in place, which numpy scalars refuse
                    if float(geo.distance_xy(shape, pose[X:X + 1], pose[Y:Y + 1])[0]) <= 1e-6:
                        yield other.id, gap

        found, best = next(under("furniture"), (None, np.inf))
        for other, gap in under("item"):
            if gap < best:
                found, best = other, gap
        return found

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
            return {"seat": "sitting", LIE: "lying"}.get(placement.anchor, "standing")
        return "held" if placement.anchor == "hand" else "idle"

    # -- the timeline ------------------------------------------------------------------------------------------

    def run(self) -> Animation:
        K = len(self.snippet.keyframes)
        columns: dict[str, list[np.ndarray]] = {i: [] for i in self.ids}
        visible: dict[str, list[bool]] = {i: [] for i in self.ids}
        labels: dict[str, list[str]] = {i: [] for i in self.ids}
        parents: dict[str, list[str | None]] = {i: [] for i in self.ids}
        anchors: dict[str, list[str | None]] = {i: [] for i in self.ids}
        reclines: dict[str, list[float]] = {i: [] for i in self.ids}  # 1 lying in bed, 0 upright
        first = {i: next(k for k in range(K) if i in self.poses[k]) for i in self.ids}
        last_seen = {i: self.poses[first[i]][i] for i in self.ids}
        keyframe_frames = []
        problems: list[WalkProblem] = []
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
                    reclines[node_id].append(1.0 if placement.anchor == LIE else 0.0)
                if present:
                    last_seen[node_id] = pose
            n += self.hold_frames
            if k == K - 1:
                break
            segment = self._transition(k)
            length = segment.frames
            # sample j of the transition is sample n - 1 + j of the animation
            for character, kind, why, j, others in segment.problems:
                problems.append(WalkProblem(character, k, kind, why, (n - 1 + j) / self.fps, others))
            for node_id in self.ids:
                entry = segment.tracks.get(node_id)
                for j in range(1, length):
                    if entry is None:  # in neither keyframe: hidden where it was last seen
                        columns[node_id].append(last_seen[node_id])
                        visible[node_id].append(False)
                        labels[node_id].append("absent")
                        parents[node_id].append(None)
                        anchors[node_id].append(None)
                        reclines[node_id].append(0.0)
                    else:
                        columns[node_id].append(entry.poses[j])
                        visible[node_id].append(entry.visible[j])
                        labels[node_id].append(entry.labels[j])
                        parents[node_id].append(entry.parents[j])
                        anchors[node_id].append(entry.anchors[j])
                        given = entry.recline[j] if entry.recline is not None else None
                        reclines[node_id].append(given if given is not None else
                                                 1.0 if entry.anchors[j] == LIE else 0.0)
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
            recline = np.array(reclines[node_id], dtype=float)
            tracks[node_id] = Track(
                id=node_id, category=category.name, kind=CHARACTER if category.is_character else OBJECT,
                positions=rows[:, [X, Y, Z]].copy(), yaw=yaw,
                head=rows[:, HEAD].copy() if category.is_character else np.zeros(n),
                visible=np.array(visible[node_id], dtype=bool), labels=tuple(labels[node_id]),
                parent=tuple(parents[node_id]), anchors=tuple(anchors[node_id]),
                recline=recline if recline.any() else None)
        order = {node_id: i for i, node_id in enumerate(self.ids)}
        problems.sort(key=lambda p: (p.transition, p.time, order[p.character], p.kind))
        return Animation(times=times, keyframe_times=times[frames], tracks=tracks, fps=self.fps,
                         keyframe_frames=frames, hold_frames=self.hold_frames, problems=tuple(problems),
                         clearance=self.clearance)

    # -- one transition ---------------------------------------------------------------------------------------

    def _transition(self, k: int) -> _Segment:
        a, b = self.poses[k], self.poses[k + 1]
        pa, pb = self.placements[k], self.placements[k + 1]
        own: dict[str, _Motion] = {}
        jobs: list[_Job] = []
        still: list[str] = []  # characters that stand (or sit) where they are: obstacles to the walkers
        rises, lies = self._bedsides(k)  # who gets out of bed, who into it: the place beside the bed they stand
        for index, i in enumerate(self.ids):
            if not self.categories[i].is_character or (i not in a and i not in b):
                continue
            if i not in b or i not in a:
                jobs.append(self._job(k, i, "exit" if i in a else "enter", index, rises.get(i), lies.get(i)))
                continue
            if pa[i].parent is not None and pa[i].parent == pb[i].parent and pa[i].anchor == pb[i].anchor:
                # seated on the same seat at both ends: turns in its seat
                own[i] = self._turn_in_place(relative_pose(a[pa[i].parent], a[i]), relative_pose(b[pb[i].parent], b[i]))
                still.append(i)
                continue
            start, end = rises.get(i, a[i]), lies.get(i, b[i])  # out of bed it walks from beside it, and so in
            distance = float(np.hypot(*(end[:2] - start[:2])))
            if distance <= 1e-3:
                own[i] = self._turn_in_place(start, end)
                still.append(i)
                continue
            jobs.append(self._job(k, i, "walk" if distance >= self.step else "step", index, rises.get(i), lies.get(i)))
        problems = []
        if jobs:
            plans = self._plan_jobs(k, jobs, still)
            standing = [i for i in still if i in a and i in b and pa[i].parent is None and pb[i].parent is None]
            aside = self._in_the_way(k, plans, standing)
            if aside:  # people standing in a walker's way step aside and back, if that does better
                more = jobs + [self._job(k, i, "step", self.ids.index(i)) for i in aside]
                others = [i for i in still if i not in aside]
                tried = self._plan_jobs(k, more, others)
                if sum(len(p.problems) for p in tried.values()) < sum(len(p.problems) for p in plans.values()):
                    plans, jobs = tried, more
                    for i in aside:
                        del own[i]
            for job in jobs:
                own[job.node_id] = plans[job.node_id].motion
                problems += plans[job.node_id].problems
        if rises or lies:
            problems = self._in_and_out_of_bed(k, own, rises, lies, problems)
        frames = max([self.min_frames] + [len(m.poses) - 1 for m in own.values()])
        segment = _Segment(frames)
        segment.problems = problems
        for i in self.ids:
            if i in a or i in b:
                self._resolve(k, i, segment, own)
        return segment

    def _plan_jobs(self, k: int, jobs: list[_Job], still: list[str]) -> dict[str, _Plan]:
        """Every walk of transition k planned around the furniture and the characters of ``still``."""
        obstacles = self._obstacles(k, set(still))
        for job in jobs:
            self._prepare(job, obstacles)
        return self._plan_all(jobs)

    def _in_the_way(self, k: int, plans: dict[str, _Plan], standing: list[str]) -> list[str]:
        """The characters of ``standing`` (on their feet, not moving) near a walk that could not keep
        clear: within reach of its way (torsos, the clearance and a step), in transition order."""
        near: set[str] = set()
        for plan in plans.values():
            if not plan.problems:
                continue
            shown = plan.mover.positions[plan.mover.visible]
            for i in standing:
                where = self.poses[k][i][:2]
                need = plan.mover.torso + self._body(self.categories[i]).torso + self.clearance + self.step
                if len(shown) and float(np.hypot(*(shown - where).T).min()) < need:
                    near.add(i)
        return [i for i in standing if i in near]

    # -- the still world of a transition -------------------------------------------------------------------------

    def _body(self, category: Category) -> _Body:
        if category.name not in self.bodies:
            self.bodies[category.name] = _Body.of(category)
        return self.bodies[category.name]

    def _obstacles(self, k: int, still: set[str]) -> list[_Obstacle]:
        """Obstacles of a transition: furniture in either keyframe (each band), and the characters that
        stand still."""
        grid = self.grid
        out = []
        for frame in (k, k + 1):
            for node in self.snippet.keyframes[frame].nodes:
                node_id = node.id
                category = self.categories[node_id]
                if category.kind == "item" or (category.is_character and node_id not in still):
                    continue
                pose = self.poses[frame][node_id]
                if frame == k + 1 and node_id in self.poses[k] and np.array_equal(self.poses[k][node_id], pose):
                    continue  # the same obstacle at both ends
                if category.is_character:
                    key = (node_id, "position", pose[:2].tobytes())
                    if key not in self.fields:
                        self.fields[key] = np.hypot(grid.gx - pose[X], grid.gy - pose[Y])
                    out.append(_Obstacle(node_id, self.fields[key], torso=self._body(category).torso))
                    continue
                for index, band in enumerate(category.bands):
                    key = (node_id, index, pose.tobytes())
                    if key not in self.fields:
                        shape = geo.pose_shape(geo.LocalShape.from_footprint(band.footprint), pose)
                        d = geo.distance_xy(shape, grid.gx, grid.gy)
                        inside = d <= 0
                        if inside.any():  # signed: a walk that starts inside leaves the shortest way
                            d = np.where(inside, -geo.boundary_distance_xy(shape, grid.gx, grid.gy), d)
                        self.fields[key] = d
                    out.append(_Obstacle(node_id, self.fields[key], pose[Z] + band.low, pose[Z] + band.high))
        return out

    def _margin(self, obstacle: _Obstacle, job: _Job) -> float | None:
        """How far the walker's centre must stay from an obstacle's: torsos plus the clearance for a standing
        character, the body's reach at the obstacle's heights for furniture (None: it passes over or under)."""
        if obstacle.torso is not None:
            return obstacle.torso + job.body.torso + self.clearance
        return job.body.reach_between(obstacle.low - job.z, obstacle.high - job.z)

    def _clearance(self, job: _Job, obstacle: _Obstacle, margin: float, x: np.ndarray, y: np.ndarray,
                   yaw: np.ndarray) -> np.ndarray:
        """How far the walker's body posed at each (x, y) turned to ``yaw`` is from one obstacle (negative:
        into it): for furniture, each band's circle against the band if they share height (inf where none
        does), as ``app.check`` measures a band against a band; for a standing character, the torso centres'
        distance less ``margin`` (both torsos and the clearance)."""
        if obstacle.torso is not None:
            return self.grid.sample(obstacle.field, x, y) - margin
        c, s = np.cos(yaw), np.sin(yaw)
        best = np.full(len(x), np.inf)
        for low, high, ox, oy, radius in job.body.circles:
            if min(obstacle.high - job.z, high) - max(obstacle.low - job.z, low) <= VERTICAL_CONTACT:
                continue
            np.minimum(best, self.grid.sample(obstacle.field, x + c * ox - s * oy, y + s * ox + c * oy) - radius,
                       out=best)
        return best

    def _keep(self, job: _Job) -> None:
        """What the walker keeps from each obstacle of ``job.obstacles`` and from the walls: ``job.keep``,
        per obstacle (obstacle, margin, hard margin, floor), and ``job.wall_floor``.

        The margin is :meth:`_margin`; the hard margin is what ``app.check`` measures (a standing character:
        the torsos without the clearance, which is kept where there is room for it); each is no more than
        the distance the walk's own ends (its keyframes' poses) keep from that obstacle: an obstacle one of
        them already comes closer to, the walk may come as close to on the way, and no closer. Each obstacle
        has its own, as the check judges a walk against each piece of furniture and each character by what
        the two keyframes it joins show of that pair: a waiter who ends his walk 4 cm into a seated
        customer's room may not pass 4 cm into a chair's back on the way (nor lose the clearance to one
        character because his end is close to another). The ``floor`` (<= 0) is how deep the ends' true
        bands (each band's footprint at the pose's yaw, as the check poses it) go into the obstacle, for
        :meth:`_clear_at` (a standing character's: 0, its hard margin being no more than the ends keep)."""
        ends = [pose for pose in (job.start if job.mode != "enter" else None, job.end if job.mode != "exit" else None)
                if pose is not None]
        x = np.array([p[X] for p in ends])
        y = np.array([p[Y] for p in ends])
        yaw = np.array([p[YAW] for p in ends])
        job.keep = []
        cells = self.grid.cells(x, y)
        half_diagonal = 0.5 * math.hypot(self.grid.rx, self.grid.ry)
        for obstacle in job.obstacles:
            if obstacle.node_id in job.exclude:
                continue
            margin = self._margin(obstacle, job)
            if margin is None:
                continue
            hard = margin - self.clearance if obstacle.torso is not None else margin
            # read at the ends only where they may be nearer than the margin or the body's reach (the field at a
            # point is at least its cell's less half a cell's diagonal)
            if ends and float(obstacle.field[cells].min()) - half_diagonal < max(margin, job.body.reach):
                near = float(self.grid.sample(obstacle.field, x, y).min())
                margin, hard = min(margin, near), min(hard, near)
                floor = min(float(self._clearance(job, obstacle, hard, x, y, yaw).min()), 0.0)
            else:
                floor = 0.0
            job.keep.append((obstacle, margin, hard, floor))
        walls = self.grid.wall_distance(x, y) - job.body.reach
        job.wall_floor = min(float(walls.min()), 0.0) if ends else 0.0

    def _margins(self, job: _Job, hard: bool = False):
        """(obstacle, margin) of each obstacle the walker must keep from: not its own, not one it passes
        over or under; with ``hard``, the margins ``app.check`` measures (:meth:`_keep`)."""
        for obstacle, margin, firm, _ in job.keep:
            yield obstacle, firm if hard else margin

    def _slack(self, job: _Job, hard: bool = False) -> np.ndarray:
        """Per cell, how far the walker's body would be from touching anything still (negative: inside), with
        the margins of :meth:`_margins`."""
        slack = self.grid.walls - job.body.reach - job.wall_floor
        for obstacle, margin in self._margins(job, hard):
            np.minimum(slack, obstacle.field - margin, out=slack)
        return slack

    def _hard_slack(self, job: _Job) -> np.ndarray:
        """The slack with the hard margins (:meth:`_slack`): ``job.slack`` itself where no margin differs."""
        if job.slack is not None and all(margin == hard for _, margin, hard, _ in job.keep):
            return job.slack
        return self._slack(job, hard=True)

    def _culprit(self, job: _Job, i: int, j: int, hard: bool = False) -> str:
        """What is nearest the walker's body at cell (i, j) (with ``hard``, by the hard margins)."""
        best, name = float(self.grid.walls[i, j] - job.body.reach - job.wall_floor), "the wall"
        for obstacle, margin in self._margins(job, hard):
            value = float(obstacle.field[i, j] - margin)
            if value < best:
                best, name = value, obstacle.node_id
        return name

    # -- routes ----------------------------------------------------------------------------------------------

    def _job(self, k: int, node_id: str, mode: str, index: int, rise: np.ndarray | None = None,
             lie: np.ndarray | None = None) -> _Job:
        """``rise`` and ``lie``: the pose beside the bed it gets out of in keyframe k (the walk starts there) and
        the one beside the bed it lies down in in keyframe k + 1 (the walk ends there)."""
        start = (self.poses[k][node_id] if rise is None else rise) if mode != "enter" else None
        end = (self.poses[k + 1][node_id] if lie is None else lie) if mode != "exit" else None
        exclude = {node_id}  # its own seats (left or reached) are no obstacle, nor is the walker itself
        for placement, beside in ((self.placements[k].get(node_id), rise), (self.placements[k + 1].get(node_id), lie)):
            if placement is not None and placement.parent is not None and beside is None:
                exclude.add(placement.parent)  # (a bed is: it walks round it from beside it, and so to it)
        return _Job(node_id, mode, start, end, self._body(self.categories[node_id]), frozenset(exclude), index)

    def _prepare(self, job: _Job, obstacles: list[_Obstacle]) -> None:
        job.obstacles = obstacles
        self._keep(job)
        if job.mode == "step":  # a short shift: no way to find, only when to make it ...
            job.route = _Route(np.array([job.start[:2], job.end[:2]]), job.start, job.end)
            job.slack = self._slack(job)
            if self._squeeze(job, job.route) >= -STEP_SQUEEZE:
                job.nominal = (np.zeros(len(self._step_over(job.start, job.end).poses)), 0)
                return
            # ... unless straight over it would go deeper into the furniture's room than where it starts
            # and ends (a barber 0.5 cm off the barber chair's back shifting 17 cm along it went 1.4 cm into
            # it): it walks the way round, as any walk does
            job.mode = "walk"
        job.slack = self._slack(job)
        job.hard = self._hard_slack(job)
        job.cost = walking_cost(job.slack, 0.0, hard=job.hard)
        job.route = self._route(job, job.cost)
        job.nominal = self._nominal(job, job.route)

    def _route(self, job: _Job, cost: np.ndarray) -> _Route:
        """The cheapest walk over ``cost``: to the keyframe's pose, or between it and the room's edge."""
        grid = self.grid
        flat = cost.ravel()
        here = job.start if job.mode != "enter" else job.end
        si, sj = grid.cell(here[X], here[Y])
        source = si * grid.nx + sj
        if job.mode == "walk":
            gi, gj = grid.cell(job.end[X], job.end[Y])
            target = gi * grid.nx + gj
            # the cheapest walk costs little more than the straight one: search no further than that
            bound = 1.2 * self._segment_cost(cost, grid.centre(source), grid.centre(target))[0] + 1.0
            costs, predecessors = grid.dijkstra(cost, source, bound)
            if not np.isfinite(costs[target]):
                costs, predecessors = grid.dijkstra(cost, source)
        else:  # the edge cell cheapest to reach, where the body is just inside the walls
            costs, predecessors = grid.dijkstra(cost, source)
            candidates = self._edge_cells(job)
            target = int(candidates[np.argmin(costs[candidates])])
        cells = [target]
        while cells[-1] != source:
            previous = predecessors[cells[-1]]
            if previous < 0:  # unreachable: cannot happen on a connected grid, but never loop forever
                cells = [target, source]
                break
            cells.append(int(previous))
        if job.mode != "enter":
            cells.reverse()  # an arrival's cells already run from the edge to its pose
        points = np.array([grid.centre(c) for c in cells])
        if len(points) == 1:
            points = np.repeat(points, 2, axis=0)
        if job.mode == "walk":
            points[0], points[-1] = job.start[:2], job.end[:2]
        elif job.mode == "exit":
            points[0] = job.start[:2]
        else:
            points[-1] = job.end[:2]
        points = self._pull(job, points, flat[np.asarray(cells if len(cells) > 1 else cells * 2)], cost)
        return self._route_through(job, self._widen(job, points))

    def _widen(self, job: _Job, points: np.ndarray) -> np.ndarray:
        """Where the way squeezes deeper into something than ``snippet check`` lets it (its hard slack below 0 on
        the way, the ends' own depth already allowed for), that stretch taken through the gap's widest line: the
        grid's way runs through cell centres, 5 cm apart, and a gap narrower than a body may be widest between
        them (a waiter's way between a chair's back and the next table went 1.6 cm into the back at a cell
        centre, where 2 cm beside it the gap has room for him). The stretch is resampled every ``WIDEN_STEP``
        and each sample moves, by up to half a cell each way, to the offset that keeps it clearest (less
        ``WIDEN_PULL`` per metre moved, so that it keeps straight where that does not matter); only samples
        that gain are moved."""
        if job.hard is None or len(points) < 2:
            return points
        way = _Route(points, job.start, job.end)
        if way.length <= 0:
            return points
        s = np.linspace(0.0, way.length, max(2, int(math.ceil(way.length / WIDEN_STEP)) + 1))
        x, y = way.at(s).T
        two = job.hard is not job.slack  # (else the hard slack is the slack: read once)
        hard = self._exact_slacks(job, x, y, both=two)[1]
        tight = np.flatnonzero(hard[1:-1] < 0.0) + 1  # (the ends stay where the keyframes put them)
        if not len(tight):
            return points
        reach = 0.5 * min(self.grid.rx, self.grid.ry)
        offsets = np.linspace(-reach, reach, WIDEN_OFFSETS)
        ox, oy = (v.ravel() for v in np.meshgrid(offsets, offsets))
        tx, ty = (x[tight, None] + ox[None]).ravel(), (y[tight, None] + oy[None]).ravel()
        tried = self._exact_slacks(job, tx, ty, both=two)[1].reshape(len(tight), -1)
        best = np.argmax(tried - WIDEN_PULL * np.hypot(ox, oy)[None], axis=1)
        gains = tried[np.arange(len(tight)), best] > hard[tight]
        if not gains.any():
            return points
        x, y = x.copy(), y.copy()
        x[tight[gains]] += ox[best[gains]]
        y[tight[gains]] += oy[best[gains]]
        # the way: its own corners before and after the squeezed samples' stretch, the samples within it
        first, last = s[tight[0] - 1], s[tight[-1] + 1]
        inside = np.column_stack([x, y])[tight[0] - 1:tight[-1] + 2]
        return np.concatenate([points[way.cumulative < first], inside, points[way.cumulative > last]])

    @staticmethod
    def _route_through(job: _Job, points: np.ndarray) -> _Route:
        """The route along ``points`` (a single point made a standstill), with an arrival's start and a
        leaver's end at the room's edge, facing the way it walks."""
        if len(points) == 1:
            points = np.repeat(points, 2, axis=0)
        route = _Route(points, job.start, job.end)
        if job.mode == "enter":
            route.start = np.array([points[0][0], points[0][1], job.end[Z], route.heading(0.0), 0.0])
        elif job.mode == "exit":
            route.end = np.array([points[-1][0], points[-1][1], job.start[Z], route.heading(route.length), 0.0])
        return route

    def _edge_cells(self, job: _Job) -> np.ndarray:
        """The flat cells where a leaver may leave the room or an arrival come in: the body just inside the
        walls, in front of a door where the spec has doors, and clear of the furniture where any is."""
        grid = self.grid
        ring = (grid.walls >= job.body.reach) & (grid.walls < job.body.reach + 1.5 * max(grid.rx, grid.ry))
        if not ring.any():
            ring = grid.walls >= grid.walls.max() - 1e-9
        if self.doors:  # through a door: the ring's cells in front of one, the body within its opening
            at_door = np.zeros_like(ring)
            for dx, dy, half in self.doors:
                at_door |= np.hypot(grid.gx - dx, grid.gy - dy) <= max(half - job.body.reach, 0.0) + \
                    job.body.reach + 1.5 * max(grid.rx, grid.ry)
            if (ring & at_door).any():
                ring = ring & at_door
        open_ring = ring & (job.slack >= 0)
        return np.flatnonzero(open_ring if open_ring.any() else ring)

    def _segment_cost(self, cost: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
        """The cost of walking straight from a to b (the trapezoid rule over half-cell samples), and the
        highest cost per metre on the way."""
        length = float(np.hypot(*(b - a)))
        n = max(2, int(math.ceil(length / (0.5 * min(self.grid.rx, self.grid.ry)))) + 1)
        w = np.linspace(0.0, 1.0, n)
        i, j = self.grid.cells(a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]))
        c = cost[i, j]
        return length * (float(c.sum()) - 0.5 * float(c[0] + c[-1])) / (n - 1), float(c.max())

    def _exact_slack(self, job: _Job, x: np.ndarray, y: np.ndarray, hard: bool = False) -> np.ndarray:
        """The job's slack (:meth:`_slack`; with ``hard``, its hard slack) at the points ``(x, y)`` themselves,
        not at the cells they fall in: each obstacle's distance field read between cell centres
        (:meth:`_Grid.sample`), less its margin, the least of them. (Reading the least field between centres
        would not do: where two obstacles are equally near, in a passage between them, it is lower between
        the centres than on either.) The field of the least is 1-Lipschitz, so only obstacles within a cell's
        diagonal of the least at a point's cell can be the least there."""
        soft, firm = self._exact_slacks(job, x, y, both=bool(hard))
        return firm if hard else soft

    def _exact_slacks(self, job: _Job, x: np.ndarray, y: np.ndarray, both: bool = True
                      ) -> tuple[np.ndarray, np.ndarray]:
        """The slack and the hard slack at the points (:meth:`_exact_slack`), each obstacle's field read once
        for both (``both`` False: the slack twice, where the hard slack is the slack)."""
        grid = self.grid
        x, y = np.atleast_1d(np.asarray(x, dtype=float)), np.atleast_1d(np.asarray(y, dtype=float))
        i, j = grid.cells(x, y)
        reach = 2 * math.hypot(grid.rx, grid.ry)
        walls = grid.wall_distance(x, y) - job.body.reach - job.wall_floor
        soft, firm = walls.copy(), walls
        near_soft = job.slack[i, j] + reach
        near_firm = job.hard[i, j] + reach if both and job.hard is not None else None
        for obstacle, margin, hard, _ in job.keep:
            values = obstacle.field[i, j]
            close = values - margin < near_soft
            if near_firm is not None:
                close_firm = values - hard < near_firm
                every = close | close_firm
            else:
                every = close
            if not every.any():
                continue
            read = grid.sample(obstacle.field, x[every], y[every])
            soft[every] = np.minimum(soft[every], np.where(close[every], read - margin, np.inf))
            if near_firm is not None:
                firm[every] = np.minimum(firm[every], np.where(close_firm[every], read - hard, np.inf))
        return soft, (firm if near_firm is not None else soft)

    def _pull(self, job: _Job, points: np.ndarray, point_cost: np.ndarray, cost: np.ndarray) -> np.ndarray:
        """String pulling: from each corner, go straight to the farthest later point of the grid path
        whose straight segment costs no more than the stretch of path it replaces, in all and at its worst
        (so a walk that starts inside an inflated zone leaves it as the grid path does, cuts no other
        corner and squeezes no deeper), and comes no nearer the furniture and the characters standing still
        than that stretch where it matters: into their room only as far as the stretch goes (the cost
        read at the cells a segment crosses misses a corner it cuts between two cell centres)."""
        steps = np.hypot(*np.diff(points, axis=0).T) * 0.5 * (point_cost[:-1] + point_cost[1:])
        spent = np.concatenate([[0.0], np.cumsum(steps)])
        # the slack and the hard slack (what the check measures) at the path's points, each a floor of its own
        two = job.hard is not None and job.hard is not job.slack
        if job.slack is not None:
            exact = self._exact_slacks(job, points[:, 0], points[:, 1], both=two)
        half_diagonal = 0.5 * math.hypot(self.grid.rx, self.grid.ry)
        out = [points[0]]
        i, n = 0, len(points)
        while i < n - 1:
            best = i + 1
            j = i + 2
            while j < n:
                total, worst = self._segment_cost(cost, points[i], points[j])
                ok = (total <= (spent[j] - spent[i]) * (1 + 1e-9) + 1e-9
                      and worst <= float(point_cost[i:j + 1].max()) + 1e-9)
                if ok and job.slack is not None:
                    a, b = points[i], points[j]
                    m = max(2, int(math.ceil(float(np.hypot(*(b - a))) / 0.02))) + 1
                    w = np.linspace(0.0, 1.0, m)
                    x, y = a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])
                    cells = self.grid.cells(x, y)
                    fields = (job.slack, job.hard) if two else (job.slack,)
                    floors = [min(float(e[i:j + 1].min()), 0.0) - 1e-3 for e in exact[:len(fields)]]
                    # the slack at a point is at least its cell's less half a cell's diagonal: read exactly only
                    # where that could be below the floor
                    doubt = np.zeros(len(x), dtype=bool)
                    for values, floor in zip(fields, floors, strict=True):
                        doubt |= values[cells] - half_diagonal < floor
                    if doubt.any():
                        read = self._exact_slacks(job, x[doubt], y[doubt], both=two)
                        ok = all(float(r.min()) >= floor for r, floor in zip(read, floors, strict=False))
                if ok:
                    best = j
                    j += 1
                else:
                    break
            out.append(points[best])
            i = best
        return np.array(out)

    # -- timing -----------------------------------------------------------------------------------------------

    def _clear_at(self, job: _Job, x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """How far the walker's body, posed at each (x, y) turned to ``yaw``, is from going deeper into the
        walls, the furniture or a character standing still than the walk's own ends go into each
        (:meth:`_clearance` less the obstacle's floor, :meth:`_keep`; negative: deeper). Read no further than
        ``NEAR`` metres: more reads as ``NEAR`` (an obstacle whose field at the points' cells says it is
        farther than that from the body is not read at all)."""
        x, y, yaw = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (x, y, yaw))
        c, s = np.cos(yaw), np.sin(yaw)
        best = np.full(len(x), NEAR)
        for _, _, ox, oy, radius in job.body.circles:
            px, py = x + c * ox - s * oy, y + s * ox + c * oy
            np.minimum(best, self.grid.wall_distance(px, py) - radius - job.wall_floor, out=best)
        cells = self.grid.cells(x, y)
        half_diagonal = 0.5 * math.hypot(self.grid.rx, self.grid.ry)
        for obstacle, _, hard, floor in job.keep:
            # the field at a point is at least its cell's less half a cell's diagonal, and every band lies within
            # the body's reach of its position (a standing character: the hard margin): a lower bound
            if float(obstacle.field[cells].min()) - half_diagonal - max(hard, job.body.reach) - floor >= NEAR:
                continue
            np.minimum(best, self._clearance(job, obstacle, hard, x, y, yaw) - floor, out=best)
        return best

    def _way(self, job: _Job, route: _Route, which: str) -> int:
        """Which way round the walker turns on the spot at the ``start`` or the ``end`` of ``route`` (+1
        anticlockwise, -1 clockwise, 0 the shorter): the shorter, unless turning that way swings the body
        deeper into the walls, the furniture or a character standing still than either pose of the turn goes
        and the longer way round does better (by more than 2 mm). Only a turn of at least ``LONG_WAY``."""
        if which in route.ways:
            return route.ways[which]
        if which == "start":
            pose, yaw0, yaw1 = route.start, route.heading(0.0), float(route.start[YAW])
        else:
            pose, yaw0, yaw1 = route.end, route.heading(max(route.length - self.step, 0.0)), float(route.end[YAW])
        diff = wrap_angle(yaw0 - yaw1)  # from the keyframe's yaw to the way's (a turn either way sweeps the same)
        way = 0
        if abs(diff) >= LONG_WAY:
            x, y = float(pose[X]), float(pose[Y])

            def worst(sweep: float) -> float:
                yaws = yaw1 + np.linspace(0.0, sweep, int(math.ceil(abs(sweep) / self.turn_step)) + 2)
                return float(self._clear_at(job, np.full(len(yaws), x), np.full(len(yaws), y), yaws).min())

            here = float(self._clear_at(job, np.array([x, x]), np.array([y, y]), np.array([yaw1, yaw0])).min())
            short = worst(diff)
            if short < min(here, 0.0) - 0.002:
                longer = worst(diff - math.copysign(2 * math.pi, diff))
                best = max(short, longer)
                if longer > short + 0.002:
                    # the turn from the keyframe's yaw goes -sign(diff) the long way: at the start it is made
                    # toward the way, at the end from the way to the keyframe's yaw, the other way about
                    way = int(-math.copysign(1, diff)) if which == "start" else int(math.copysign(1, diff))
                if which == "start" and self._walk_out(job, route) > best + 0.002:
                    way = WALK_OUT
        route.ways[which] = way
        return way

    def _walk_out(self, job: _Job, route: _Route) -> float:
        """How clear (:meth:`_clear_at`) a walk that starts without turning on the spot keeps: it sets off along
        its way turning as it goes (at most ``turn_rate``), as one steps out of a corner too tight to turn in."""
        total, travelled = _trapezoid(route.length, self.speed, self.accel)
        yaw, target = float(route.start[YAW]), route.heading(0.0)
        xs, ys, yaws = [], [], []
        for j in range(1, int(math.ceil(total * self.fps)) + 1):
            along = travelled(j / self.fps)
            yaw = _approach(yaw, route.heading(along), self.turn_step, True)
            px, py = route.at(along)
            xs.append(px)
            ys.append(py)
            yaws.append(yaw)
            if abs(wrap_angle(target - yaw)) <= math.radians(30) and along > PIVOT:
                break
        if not xs:
            return -math.inf
        return float(self._clear_at(job, np.array(xs), np.array(ys), np.array(yaws)).min())

    def _turn_frames(self, job: _Job, route: _Route) -> int:
        """Samples of turning on the spot toward the way out (within 30°), the head to the front (none for
        an arrival)."""
        if job.mode == "enter":
            return 0
        target = route.heading(0.0)
        way = self._way(job, route, "start")
        if way == WALK_OUT:
            return 0
        yaw, head, n = float(route.start[YAW]), float(route.start[HEAD]), 0
        while abs(wrap_angle(target - yaw)) > math.radians(30) or head != 0.0:
            yaw = _approach(yaw, target, self.turn_step, True, way)
            head = _approach(head, 0.0, self.turn_step, False)
            n += 1
            if n > 10 * self.fps:  # pragma: no cover - a turn takes at most π / turn_rate
                break
        return n

    def _nominal(self, job: _Job, route: _Route) -> tuple[np.ndarray, int]:
        """The walk on its own: turn, then the trapezoid: distance along the route per sample."""
        turn = self._turn_frames(job, route)
        total, travelled = _trapezoid(route.length, self.speed, self.accel)
        walk = int(math.ceil(total * self.fps))
        s = [0.0] * (turn + 1) + [travelled(j / self.fps) for j in range(1, walk)] + ([route.length] if walk else [])
        return np.array(s), turn

    def _timed(self, job: _Job, route: _Route, movers: list[_Mover], needs: list[float]
               ) -> tuple[np.ndarray, int, int] | None:
        """The earliest timing along ``route`` that keeps ``needs[m]`` from each mover: (distance per
        sample, samples of turning, first sample there), or None."""
        length = route.length
        S = int(math.ceil(length / self.unit - 1e-9)) if length > 0 else 0
        unit = length / S if S else 0.0
        points = route.at(np.arange(S + 1) * unit)
        turn = self._turn_frames(job, route)
        last = max(len(m.positions) for m in movers)
        free = np.ones((last + 1, S + 1), dtype=bool)
        low, high = points.min(axis=0), points.max(axis=0)
        for mover, need in zip(movers, needs, strict=True):
            if need <= 0:
                continue
            p, shown = mover.extended(last + 1)
            near = shown & np.all(p > low - need, axis=1) & np.all(p < high + need, axis=1)
            rows = np.flatnonzero(near)
            if len(rows):
                dx = points[None, :, 0] - p[rows, None, 0]
                dy = points[None, :, 1] - p[rows, None, 1]
                free[rows] &= dx * dx + dy * dy >= need * need
        walk = int(math.ceil(_trapezoid(length, self.speed, self.accel)[0] * self.fps))
        result = _schedule(free, free[last], self.levels, turn, park=job.mode != "exit", flexible=job.mode == "enter",
                           horizon=turn + last + walk + 2 * self.levels + 10)
        if result is None:
            return None
        units, first = result
        s = np.concatenate([np.zeros(first), units * unit])
        s[-1] = length
        return s, turn, first

    # -- planning the walkers of a transition -------------------------------------------------------------------

    def _need(self, job: _Job, mover: _Mover) -> float:
        """How far apart the two torsos' centres stay: both torsos and the clearance, or less where both
        keyframes of the transition already have them closer."""
        need = job.body.torso + mover.torso + self.clearance
        if job.mode != "enter" and mover.start is not None:
            need = min(need, float(np.hypot(*(job.start[:2] - mover.start))) - 1e-6)
        if job.mode != "exit" and mover.end is not None:
            need = min(need, float(np.hypot(*(job.end[:2] - mover.end))) - 1e-6)
        return max(need, 0.0)

    def _plan_all(self, jobs: list[_Job]) -> dict[str, _Plan]:
        """Prioritised planning: the longest walk first (arrivals last), each around those before it. A
        walk hemmed in by walkers still to be planned (its way round where they stand would squeeze past
        furniture, and its own way would not) lets them go first, once per pair, and waits for them
        instead. A walk that finds no way goes to the front once and all are planned again; at the front
        again and still without a way, it keeps what distance it can."""
        order = sorted(jobs, key=lambda j: (j.mode == "enter", -len(j.nominal[0]), j.index))
        promoted: set[str] = set()
        after: set[tuple[str, str]] = set()  # (a, b): a has let b go first
        while True:
            movers: list[_Mover] = []
            plans: dict[str, _Plan] = {}
            failed = deferred = None
            for index, job in enumerate(order):
                later = order[index + 1:]
                plan = self._plan(job, movers, later, relax=job.node_id in promoted)
                if isinstance(plan, list):  # hemmed in by these
                    first = [b for b in plan if (job.node_id, b.node_id) not in after
                             and (b.node_id, job.node_id) not in after]
                    if first:
                        after.update((job.node_id, b.node_id) for b in first)
                        deferred = order[:index] + first + [job] + [j for j in later if j not in first]
                        break
                    plan = self._plan(job, movers, later, relax=job.node_id in promoted, defer=False)
                if plan is None:
                    failed = job
                    break
                plans[job.node_id] = plan
                movers.append(plan.mover)
            if deferred is not None:
                order = deferred
                continue
            if failed is None:
                return plans
            promoted.add(failed.node_id)
            order = [failed] + [j for j in order if j is not failed]

    def _plan(self, job: _Job, movers: list[_Mover], later: list[_Job], relax: bool,
              defer: bool = True) -> _Plan | list[_Job] | None:
        """One walk around the movers planned before it (None: no way found, unless ``relax``). With
        ``defer``, the walkers of ``later`` that hem it in (a list) when its way round where they stand
        squeezes past furniture or them more than its own way squeezes past furniture, or when it finds no
        way at all while they stand there; without, it then takes its own way past them. Where no timing of
        its ways keeps clear, or only of one that squeezes past furniture, it searches space-time
        (:meth:`_space_time`) before it gives up or (``relax``) comes closer than it should."""
        needs = [self._need(job, m) for m in movers]
        if job.mode == "step":
            return self._plan_step(job, movers, needs, later, relax)
        route, slack, near = self._around_the_waiting(job, later)
        # round where they stand, past the furniture or them (each measured beyond its own ends)
        squeeze = min(self._squeeze(job, route), self._squeeze(job, route, slack))
        if near and squeeze < min(self._squeeze(job, job.route), 0.0) - 0.01:
            if defer:
                return near
            # they went first already and it found no way then: it takes its own way, they step out of it
            route, slack, later = job.route, job.slack, [other for other in later if other not in near]
        s, turn = job.nominal if route is job.route else self._nominal(job, route)
        motion = self._walk_motion(job, route, s, turn, 0)
        if all(_closest(motion.positions, np.array(motion.visible), motion.after, m)[0] >= need - 1e-9
               for m, need in zip(movers, needs, strict=True)):
            return self._finish(job, route, motion, movers, needs)
        patience = len(s) - 1 + PATIENCE * self.fps
        best = None
        base = route
        for route in self._candidates(job, base, slack, movers, needs):
            timed = self._timed(job, route, movers, needs)
            if timed is not None and (best is None or len(timed[0]) < len(best[1][0])):
                best = (route, timed)
            if best is not None and len(best[1][0]) - 1 <= patience:
                break
        if best is None or self._squeeze(job, best[0]) < min(self._squeeze(job, job.route), 0.0) - 0.01:
            # no timed way keeps clear of them, or only one that squeezes past furniture: search space-time
            found = self._space_time(job, movers, needs, later)
            if found is not None:
                return found
        if best is None and relax:
            for share in (1.0, 0.75, 0.5, 0.25, 0.0):  # the torsos touching, then overlapping more and more
                relaxed = [min(need, share * (job.body.torso + m.torso)) for m, need in zip(movers, needs, strict=True)]
                timed = self._timed(job, base, movers, relaxed)
                if timed is not None:
                    best = (base, timed)
                    break
        if best is None:
            return near if defer and near else None  # no way while they stand there: let them go first
        route, (s, turn, first) = best
        return self._finish(job, route, self._walk_motion(job, route, s, turn, first), movers, needs)

    def _plan_step(self, job: _Job, movers: list[_Mover], needs: list[float], later: list[_Job],
                   relax: bool) -> _Plan | None:
        """A short shift, made as soon as it keeps clear of the movers (it waits for them to pass); where
        waiting cannot do, it steps out of their way and back (:meth:`_space_time`)."""
        shift = self._step_over(job.start, job.end)
        last = max((len(m.positions) for m in movers), default=0)
        for delay in range(last + 2):
            motion = _Motion([job.start.copy()] * delay + shift.poses, [False] * delay + shift.moving)
            visible = np.ones(len(motion.poses), dtype=bool)
            if all(_closest(motion.positions, visible, True, m)[0] >= need - 1e-9
                   for m, need in zip(movers, needs, strict=True)):
                return self._finish(job, job.route, motion, movers, needs)
        found = self._space_time(job, movers, needs, later)
        if found is not None:
            return found
        return self._finish(job, job.route, shift, movers, needs) if relax else None

    def _squeeze(self, job: _Job, route: _Route, slack: np.ndarray | None = None) -> float:
        """How far a route goes into the room of furniture and characters standing still (the job's slack,
        or ``slack``), beyond its ends (0 when it keeps clear, negative metres otherwise)."""
        if route.length <= 0:
            return 0.0
        along = route.at(np.append(np.arange(0.0, route.length, 0.02), route.length))
        exact = self._exact_slack(job, along[:, 0], along[:, 1])
        if slack is not None:  # where the walkers still to come stand: their disks, read at the cells
            cells = self.grid.cells(along[:, 0], along[:, 1])
            exact = np.where(slack[cells] < job.slack[cells] - 1e-12, np.minimum(exact, slack[cells]), exact)
        slack = exact
        return min(float(slack.min()) - min(float(slack[0]), float(slack[-1]), 0.0), 0.0)

    def _around_the_waiting(self, job: _Job, later: list[_Job]) -> tuple[_Route, np.ndarray, list[_Job]]:
        """The walk's way around the places where the walkers planned after it stand when the transition
        starts (they have not moved yet as far as it knows), its slack field and those walkers: its
        shortest way and its own slack when none stands near that way."""
        grid = self.grid
        near = []
        along = job.route.at(np.append(np.arange(0.0, job.route.length, 0.02), job.route.length))
        for other in later:
            if other.mode == "enter":
                continue
            where = other.start[:2]
            need = job.body.torso + other.body.torso + self.clearance
            for mine in (job.start if job.mode != "enter" else None, job.end if job.mode != "exit" else None):
                if mine is not None:  # never a wall around its own ends
                    need = min(need, float(np.hypot(*(mine[:2] - where))) - 1e-6)
            if need > 0 and float(np.hypot(*(along - where).T).min()) < need + 0.1:
                near.append((where, need, other))
        if not near:
            return job.route, job.slack, []
        slack = job.slack.copy()
        for (x, y), need, _ in near:
            np.minimum(slack, np.hypot(grid.gx - x, grid.gy - y) - need, out=slack)
        return self._route(job, walking_cost(slack, 0.0, hard=job.hard)), slack, [other for _, _, other in near]

    def _candidates(self, job: _Job, route: _Route, slack: np.ndarray, movers: list[_Mover], needs: list[float]):
        """Ways to try: ``route``, then around where the others stand for a while, then also around where
        they walk."""
        yield route
        grid = self.grid
        slack = slack.copy()
        swept = np.zeros(slack.shape, dtype=bool)
        dwell = max(1, int(round(DWELL * self.fps)))
        for mover, need in zip(movers, needs, strict=True):
            if need <= 0:
                continue
            places = []
            still = np.concatenate([[False], np.hypot(*np.diff(mover.positions, axis=0).T) <= MIN_SPEED])
            run = 0
            for t in range(len(mover.positions)):
                run = run + 1 if still[t] and mover.visible[t] else 0
                if run == dwell:
                    places.append(mover.positions[t])
            if mover.stays:
                places.append(mover.positions[-1])
            for x, y in places:
                np.minimum(slack, np.hypot(grid.gx - x, grid.gy - y) - need, out=slack)
            shown = mover.positions[mover.visible]
            if len(shown):
                mask = np.zeros(slack.shape, dtype=bool)
                mask[grid.cells(shown[:, 0], shown[:, 1])] = True
                swept |= distance_transform_edt(~mask, sampling=(grid.ry, grid.rx)) < need
        cost = walking_cost(slack, 0.0, hard=job.hard)
        yield self._route(job, cost)
        yield self._route(job, cost + DETOUR_COST * swept)

    def _finish(self, job: _Job, route: _Route, motion: _Motion, movers: list[_Mover], needs: list[float]) -> _Plan:
        """The plan of a walk, with what it could not do."""
        problems = []
        positions = motion.positions
        # squeezed past furniture or standing characters (what the check measures), more than at its ends; or,
        # short of that, closer to a standing character than the clearance
        if route.length > 0 and job.mode != "step":
            s = np.append(np.arange(0.0, route.length, 0.02), route.length)
            along = route.at(s)
            i, j = self.grid.cells(along[:, 0], along[:, 1])
            hard = self._exact_slack(job, along[:, 0], along[:, 1], hard=True) if job.hard is not None else None
            slack = self._exact_slack(job, along[:, 0], along[:, 1])
            where = {"walk": "to its pose", "exit": "out of the room", "enter": "in from the room's edge"}[job.mode]
            for values, kind in ((hard, "blocked"), (slack, "crowded")):
                if values is None:
                    continue
                worst = int(np.argmin(values))
                if values[worst] < min(values[0], values[-1], 0.0) - 0.01:
                    culprit = self._culprit(job, int(i[worst]), int(j[worst]), hard=kind == "blocked")
                    sample = int(np.argmin(np.hypot(*(positions - along[worst]).T)))
                    why = (f"no way {where} keeps clear of the furniture and the characters standing still: it "
                           f"squeezes {-values[worst] * 100:.0f} cm into {culprit}'s room" if kind == "blocked" else
                           f"no way {where} keeps the clearance from the characters standing still: it passes "
                           f"{-values[worst] * 100:.0f} cm into {culprit}'s clearance")
                    problems.append((job.node_id, kind, why, sample, (culprit,)))
                    break
        visible = np.array(motion.visible if motion.visible is not None else [True] * len(motion.poses))
        for mover, need in zip(movers, needs, strict=True):
            distance, sample = _closest(positions, visible, motion.after, mover)
            if distance < need - 0.005:
                problems.append((job.node_id, "crowded", f"cannot keep clear of {mover.node_id}: their torso "
                                 f"centres come {distance:.2f} m apart ({need:.2f} m kept elsewhere)", sample,
                                 (mover.node_id,)))
        mover = _Mover(job.node_id, positions, visible, motion.after, job.body.torso,
                       None if job.mode == "enter" else job.start[:2], None if job.mode == "exit" else job.end[:2])
        return _Plan(motion, mover, problems)

    # -- the fallback: a search in space-time ----------------------------------------------------------------

    def _space_time(self, job: _Job, movers: list[_Mover], needs: list[float], later: list[_Job]) -> _Plan | None:
        """A walk found by searching space and time together, for when none of the ways of
        :meth:`_candidates`, however timed, keeps clear (:func:`_earliest_path`): the cells of the walking
        grid it may be in at each step of ``SPACE_TIME_STEP`` samples are those clear of the furniture and
        the characters standing still (near its own ends: no deeper than there, less deep with every step
        away), at least ``needs[m]`` from each mover at the samples of that step and the samples next to
        it, and round the places where the walkers of ``later`` stand; each step it walks at most the
        walking speed, straight over such cells, until it is at its goal where it may then stay (a leaver:
        at the room's edge; an arrival comes in at the edge when it may). The cells it went through, its
        waits and detours kept, are its way. That way is timed as any other (:meth:`_timed`: first pulled
        straight between the places where it waits, then cell by cell); where no timing within the
        acceleration limit keeps clear, it is walked as the search found it (:meth:`_as_found`). None when
        no way exists, or none of these keeps clear."""
        grid = self.grid
        m = SPACE_TIME_STEP
        if job.slack is None:  # a step: no way was needed until now
            job.slack = self._slack(job)
        if job.hard is None:
            job.hard = self._hard_slack(job)
        slack = job.slack.copy()
        for other in later:  # round where those planned after it stand (they have not moved, as far as it knows)
            if other.mode == "enter":
                continue
            where = other.start[:2]
            need = job.body.torso + other.body.torso + self.clearance
            for mine in (job.start, job.end):
                if mine is not None:  # never a wall around its own ends
                    need = min(need, float(np.hypot(*(mine[:2] - where))) - 1e-6)
            if need > 0:
                np.minimum(slack, np.hypot(grid.gx - where[0], grid.gy - where[1]) - need, out=slack)
        # the cells of its own ends stand for the ends themselves: the distances to the movers are measured
        # from there, and near them it may be as deep in the furniture as there, a little less with every step
        gx, gy = grid.gx.copy(), grid.gy.copy()
        threshold = np.zeros(slack.shape)
        ends = []
        for pose in (job.start, job.end):
            if pose is None:
                continue
            i, j = grid.cell(pose[X], pose[Y])
            ends.append(i * grid.nx + j)
            gx[i, j], gy[i, j] = pose[X], pose[Y]
            np.minimum(threshold, slack[i, j] - 1e-9 + 0.5 * np.hypot(grid.gx - pose[X], grid.gy - pose[Y]),
                       out=threshold)
        static = slack >= threshold
        static.flat[ends] = True
        # the movers: a step's mask keeps clear of them at its sample and the samples next to it, so that a
        # walk straight from one step's cell to the next keeps clear in between as well
        last = max((len(mover.positions) for mover in movers), default=1)
        steps = last // m + 2
        samples = m * steps + m
        free = np.repeat(static[None], steps + 1, axis=0)
        after = static.copy()
        for mover, need in zip(movers, needs, strict=True):
            if need <= 0:
                continue
            positions, shown = mover.extended(samples)
            for step in range(steps + 1):
                window = range(max(0, m * step - m + 1), m * step + m)
                for t in (t for t in window if shown[t]):
                    self._clear_around(free[step], gx, gy, positions[t], need)
            if mover.stays:
                self._clear_around(after, gx, gy, mover.positions[-1], need)
        cost = walking_cost(slack, 0.0, hard=job.hard)
        if job.mode == "enter":
            start, sources = None, np.zeros(static.shape, dtype=bool)
            sources.flat[self._edge_cells(job)] = True
            rank = grid.distances(cost, np.flatnonzero(sources)).reshape(static.shape)
        else:
            start, sources = ends[0], None
            rank = grid.distances(cost, [start]).reshape(static.shape)
        goal = np.zeros(static.shape, dtype=bool)
        if job.mode == "exit":
            goal.flat[self._edge_cells(job)] = True
        else:
            goal.flat[ends[-1]] = True
        reach = self.speed * m / self.fps  # a step's walk at the walking speed
        offsets = np.array([(di, dj) for di in range(-3 * m, 3 * m + 1) for dj in range(-3 * m, 3 * m + 1)
                            if math.hypot(di * grid.ry, dj * grid.rx) <= reach + 1e-9])
        moves = _moves(static, offsets)
        # it turns on the spot before it walks: it stays at its start as long as the first heading of the
        # way found takes to turn to (and again, twice at most: with the turn it may set off elsewhere)
        found, hold = None, 0
        for _ in range(3):
            path = _earliest_path(free, after, start, sources, goal, offsets, moves, rank, park=job.mode != "exit",
                                  hold=-(-hold // m), horizon=steps + grid.nx + grid.ny)
            if path is None:
                break
            found = (path, hold)
            route = self._space_route(job, path[0], None)
            turn = self._turn_frames(job, route)
            if turn <= hold:
                break
            hold = turn
        if found is None:
            return None
        (cells, first), hold = found
        for pulled in (cost, None):  # timed within the acceleration limit, as any other way
            route = self._space_route(job, cells, pulled)
            timed = self._timed(job, route, movers, needs) if movers else (*self._nominal(job, route), 0)
            if timed is not None:
                plan = self._finish(job, route, self._walk_motion(job, route, *timed), movers, needs)
                if not plan.problems:
                    return plan
        return self._as_found(job, cells, first, hold, movers, needs)

    def _as_found(self, job: _Job, cells: np.ndarray, first: int, hold: int, movers: list[_Mover],
                  needs: list[float]) -> _Plan | None:
        """The walk through the cells of a space-time search (one per step from step ``first``) timed as
        the search found it: straight from one step's cell to the next, at most the walking speed (but
        starting and stopping at once), after ``hold`` samples of turning on the spot. None where it does
        not keep clear after all (between the steps)."""
        m = SPACE_TIME_STEP
        route = self._space_route(job, cells, None)
        along = np.zeros(len(cells))  # metres along the route at each step
        index = 0
        for n in range(1, len(cells)):
            index += cells[n] != cells[n - 1]
            along[n] = route.cumulative[min(index, len(route.cumulative) - 1)]
        steps = m * (first + np.arange(len(cells)))
        s = list(np.interp(np.arange(steps[-1] + 1), steps, along))
        limit = self.speed / self.fps
        for t in range(1, len(s)):  # the first cell's centre lies up to half a cell off its start
            s[t] = min(s[t], s[t - 1] + limit)
        while s[-1] < route.length - 1e-12:
            s.append(min(route.length, s[-1] + limit))
        s[-1] = route.length
        arrival = job.mode == "enter"
        motion = self._walk_motion(job, route, np.array(s), 0 if arrival else hold, m * first if arrival else 0)
        visible = np.array(motion.visible if motion.visible is not None else [True] * len(motion.poses))
        if any(_closest(motion.positions, visible, motion.after, mover)[0] < need - 0.005
               for mover, need in zip(movers, needs, strict=True)):
            return None
        plan = self._finish(job, route, motion, movers, needs)
        return None if plan.problems else plan

    def _clear_around(self, mask: np.ndarray, gx: np.ndarray, gy: np.ndarray, centre: np.ndarray,
                      radius: float) -> None:
        """Takes out of ``mask`` the cells whose points (``gx``, ``gy``) lie within ``radius`` of ``centre``."""
        grid = self.grid
        i0, j0 = grid.cell(centre[0] - radius, centre[1] - radius)
        i1, j1 = grid.cell(centre[0] + radius, centre[1] + radius)
        box = (slice(i0, i1 + 1), slice(j0, j1 + 1))
        mask[box] &= (gx[box] - centre[0]) ** 2 + (gy[box] - centre[1]) ** 2 >= radius * radius

    def _space_route(self, job: _Job, cells: np.ndarray, cost: np.ndarray | None) -> _Route:
        """The way through the cells a space-time search found (one per step, waits repeating a cell): from
        the job's start to its end (an arrival from its first cell, a leaver to its last), pulled straight
        over ``cost`` between the places where it waits (None: cell by cell)."""
        grid = self.grid
        points, pinned = [], []
        for n, cell in enumerate(cells):
            if n and cell == cells[n - 1]:
                pinned[-1] = True  # it waits here
                continue
            if n == 0 and job.mode != "enter":
                points.append(np.array(job.start[:2], dtype=float))
            else:
                points.append(grid.centre(cell))
            pinned.append(n == 0)
        if job.mode != "exit":
            if len(points) == 1:
                points.append(np.array(job.end[:2], dtype=float))
                pinned.append(True)
            else:
                points[-1] = np.array(job.end[:2], dtype=float)
        pinned[-1] = True
        points = np.array(points)
        if cost is not None and len(points) > 2:
            pulled = [points[:1]]
            corners = np.flatnonzero(pinned)  # its first and last point among them
            for a, b in zip(corners[:-1], corners[1:], strict=True):
                stretch = points[a:b + 1]
                flat = cost[grid.cells(stretch[:, 0], stretch[:, 1])]
                pulled.append(self._pull(job, stretch, flat, cost)[1:])
            points = np.concatenate(pulled)
        return self._route_through(job, points)

    # -- motions ------------------------------------------------------------------------------------------------

    def _turn_in_place(self, start: np.ndarray, end: np.ndarray, peak: float = 1.0) -> _Motion:
        """A pose that turns body and head (rate-limited) and shifts (eased) from start to end, in
        whatever frame both are given; the shift's mean speed is ``speed / peak``."""
        shift = float(np.linalg.norm(end[:3] - start[:3]))
        move_frames = int(math.ceil(peak * shift / self.speed * self.fps)) if shift > 0 else 0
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

    def _step_over(self, start: np.ndarray, end: np.ndarray) -> _Motion:
        """A short shift: it turns on the spot into the keyframe's yaws, then steps over (eased), so that
        what reaches forward (the knees) points where the keyframe has it while it steps."""
        turned = start.copy()
        turned[YAW], turned[HEAD] = end[YAW], end[HEAD]
        turn = self._turn_in_place(start, turned)
        step = self._turn_in_place(turned, end, peak=1.5)  # the smoothstep's fastest is 1.5 times its mean
        return _Motion(turn.poses + step.poses[1:], turn.moving + step.moving[1:])

    def _walk_motion(self, job: _Job, route: _Route, s: np.ndarray, turn: int, first: int) -> _Motion:
        """The samples of a walk along ``route``: ``s[t]`` metres along at sample t; it turns on the spot
        for samples 1..``turn`` and is not there before sample ``first`` (an arrival); then it turns into
        the keyframe's pose, or (a leaver) is gone the sample after it reaches the edge."""
        start, end = route.start, route.end
        length = route.length
        start_way = self._way(job, route, "start") if job.mode != "enter" else 0
        start_way = 0 if start_way == WALK_OUT else start_way  # (no turn on the spot: ``turn`` is 0)
        end_way = self._way(job, route, "end") if job.mode != "exit" else 0
        poses = [start.copy()]
        moving = [False]
        current = start.copy()
        floor = []  # how clear the start keeps (at most 0), once asked: the walk's first steps turn no deeper

        def turn_clear(pose: np.ndarray, yaw: float) -> float:  # :meth:`_turn_clear` against the start's clearance
            if not floor:
                floor.append(min(float(self._clear_at(job, start[X], start[Y], start[YAW])[0]), 0.0))
            return self._turn_clear(job, pose, yaw, floor[0])

        for t in range(1, len(s)):
            current = current.copy()
            if t <= turn:  # turn on the spot toward the way out, the head to the front
                yaw = _approach(current[YAW], route.heading(0.0), self.turn_step, True, start_way)
                if yaw != current[YAW]:
                    yaw = turn_clear(current, yaw)
                current[YAW] = yaw
                current[HEAD] = _approach(current[HEAD], 0.0, self.turn_step, False)
                moving.append(False)
            else:  # walk, turning with the path
                current[[X, Y]] = route.at(float(s[t]))
                current[Z] = start[Z] + (end[Z] - start[Z]) * (s[t] / length if length > 0 else 1.0)
                if s[t] < length - 1e-6:
                    # the last ``step`` metres it steps into the keyframe's pose already turning to its yaw
                    near = job.mode != "exit" and length - s[t] < self.step
                    target = end[YAW] if near else route.heading(float(s[t]))
                    yaw = _approach(current[YAW], target, self.turn_step, True, end_way if near else 0)
                    if not near and job.mode != "enter" and s[t] < PIVOT and yaw != current[YAW]:
                        yaw = turn_clear(current, yaw)
                    current[YAW] = yaw
                moving.append(t >= first)
            poses.append(current)
        current = current.copy()
        current[[X, Y, Z]] = end[[X, Y, Z]]
        visible = [t >= max(first, job.mode == "enter") for t in range(len(poses))]  # sample 0 is keyframe k
        if job.mode == "exit":  # gone the sample after it got there
            poses[-1] = current
            poses.append(current.copy())
            moving.append(False)
            visible.append(False)
            self._pivot_near_ends(job, route, poses, s)
            return _Motion(poses, moving, path=route.points, visible=visible, after=False)
        # turn into the keyframe's body and head yaw
        while current[YAW] != end[YAW] or current[HEAD] != end[HEAD]:
            current = current.copy()
            current[YAW] = _approach(current[YAW], end[YAW], self.turn_step, True, end_way)
            current[HEAD] = _approach(current[HEAD], end[HEAD], self.turn_step, False)
            poses.append(current)
            moving.append(False)
            visible.append(True)
        poses[-1] = end.copy()
        self._pivot_near_ends(job, route, poses, s)
        return _Motion(poses, moving, path=route.points, visible=visible)

    def _turn_clear(self, job: _Job, pose: np.ndarray, yaw: float, floor: float) -> float:
        """The yaw the turn on the spot at a walk's start and its first steps (within ``PIVOT`` metres of the
        start) turn ``pose`` to, toward ``yaw`` (one step of the turn): all the way, half of it, or not at all,
        whichever turns furthest and keeps the body no deeper into the walls, the furniture or a character standing
        still (:meth:`_clear_at`) than ``floor``, the start's own; where none does, whichever keeps clearest. The
        turn on the spot stops within 30 degrees of the way's heading, which looks 0.4 m ahead, and the first
        steps turn the rest: a waiter standing with his knees 2 mm off a chair's seat, whose way leaves past the
        seat's corner, swung his knees 1.1 cm into it facing the way before he had stepped out from beside it
        (and one turning on the spot toward such a way, 1.8 cm). He turns as far as keeps clear, steps out, then
        turns the rest of the way."""
        here = float(pose[YAW])
        yaws = np.array([yaw, here + 0.5 * wrap_angle(yaw - here), here])
        clear = self._clear_at(job, np.full(3, float(pose[X])), np.full(3, float(pose[Y])), yaws)
        keeps = np.flatnonzero(clear >= floor)
        return float(yaws[keeps[0]] if len(keeps) else yaws[int(np.argmax(clear))])

    def _pivot_near_ends(self, job: _Job, route: _Route, poses: list[np.ndarray], s: np.ndarray) -> None:
        """Where turning near an end of the walk swings a band of the body held forward of its centre (the
        knees) deeper into the furniture than the keyframe's pose has it, it turns about that band instead,
        as one turns on one's feet: within ``PIVOT`` metres of the end the position gives way by what the
        band would have swung, less with every centimetre walked. Changes ``poses`` in place, and only
        where that keeps the body further from the furniture (by more than 2 mm)."""
        offsets = [(ox, oy) for *_, ox, oy, _ in job.body.circles if ox or oy]
        if not offsets or len(poses) < 3:
            return
        n = len(poses)
        along = np.array([float(s[t]) if t < len(s) else route.length for t in range(n)])
        ends = []
        if job.mode != "enter":
            ends.append((0, along))
        if job.mode != "exit":
            ends.append((n - 1, route.length - along))
        for anchor, gone in ends:
            weight = np.clip(1.0 - gone / PIVOT, 0.0, 1.0)
            region = np.array([t for t in range(n) if weight[t] > 0 and t != anchor], dtype=int)
            if not len(region):
                continue
            x, y = np.array([poses[t][X] for t in region]), np.array([poses[t][Y] for t in region])
            yaws = np.array([float(poses[t][YAW]) for t in region])
            yaw0 = float(poses[anchor][YAW])
            before = float(self._clear_at(job, x, y, yaws).min())
            here = float(self._clear_at(job, poses[anchor][X], poses[anchor][Y], yaw0)[0])
            if before >= min(here, 0.0) - 0.002:
                continue
            best = None
            for ox, oy in offsets:
                cd, sd = math.cos(yaw0) - np.cos(yaws), math.sin(yaw0) - np.sin(yaws)
                sx = x + weight[region] * (cd * ox - sd * oy)
                sy = y + weight[region] * (sd * ox + cd * oy)
                worst = float(self._clear_at(job, sx, sy, yaws).min())
                if worst > before + 0.002 and (best is None or worst > best[0]):
                    best = (worst, sx, sy)
            if best is not None:
                for t, px, py in zip(region, best[1], best[2], strict=True):
                    poses[t] = poses[t].copy()
                    poses[t][X], poses[t][Y] = px, py

    # -- in and out of bed -------------------------------------------------------------------------------------

    def _bedsides(self, k: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Who gets out of bed in transition k (lying in keyframe k, not in that bed in k + 1) and who gets into
        one (lying in k + 1, not in that bed in k), each with the pose beside the bed it stands at."""
        a, b = self.poses[k], self.poses[k + 1]
        pa, pb = self.placements[k], self.placements[k + 1]
        rises, lies = {}, {}
        for i in self.ids:
            if not self.categories[i].is_character:
                continue
            if i in a and i in b and pa[i].parent == pb[i].parent and pa[i].anchor == pb[i].anchor:
                continue  # in the same bed at both ends (or in no bed): it turns there
            if i in a and pa[i].anchor == LIE:
                rises[i] = self._bedside(k, k, i, pa[i].parent, b[i] if i in b and pb[i].anchor != LIE else None)
            if i in b and pb[i].anchor == LIE:
                lies[i] = self._bedside(k, k + 1, i, pb[i].parent, a[i] if i in a and pa[i].anchor != LIE else None)
        return rises, lies

    def _bedside(self, k: int, frame: int, node_id: str, bed: str, toward: np.ndarray | None = None) -> np.ndarray:
        """Where a character lying on ``bed`` in keyframe ``frame`` (k or k + 1) stands up in transition k (or
        stands before it lies down): beside the bed's long side, level with the body (up to 0.6 m towards the
        feet or the head), its back to the bed. Of the places with room to stand (``ROOM_TO_STAND`` from the
        walls, the other furniture and the other characters where both keyframes of the transition have them) the
        nearest to where it walks to (or comes from), ``toward``; without one, or where none has room, the one
        with the most room (the first when several have as much)."""
        pose, place = self.poses[frame][bed], self.categories[bed].lie
        reach = self._body(self.categories[node_id]).reach
        poses = geo.ArrayPoses(pose)
        across = (-place.head[1], place.head[0])  # the bed's left of the lying body, in its frame
        outline = outline_points(self.categories[bed].footprint)
        places = []  # (room, place)
        for side in (1.0, -1.0):
            gap = chord(outline, place.offset, (side * across[0], side * across[1]))[0] + reach + 0.05
            for along in (0.0, 0.3, -0.3, 0.6, -0.6):  # beside the hips, or towards the feet or the head
                lx = place.offset[0] + side * across[0] * gap - place.head[0] * along
                ly = place.offset[1] + side * across[1] * gap - place.head[1] * along
                x, y = (float(c) for c in geo.to_world(poses, lx, ly))
                facing = math.atan2(*reversed(geo.rotate(poses, side * across[0], side * across[1])))
                room = min(self._room_at(f, node_id, bed, x, y, reach) for f in (k, k + 1))
                places.append((room, np.array([x, y, 0.0, float(facing), 0.0])))
        roomy = [place for room, place in places if room >= ROOM_TO_STAND]
        if toward is not None and roomy:
            return min(roomy, key=lambda place: float(np.hypot(*(place[:2] - toward[:2]))))
        return max(places, key=lambda entry: entry[0])[1]  # (max keeps the first of equals)

    def _room_at(self, k: int, node_id: str, bed: str, x: float, y: float, reach: float) -> float:
        """How much room a character standing at (x, y) in keyframe k has: its distance to the walls, to the
        other furniture and to the other characters, less its reach (and theirs)."""
        out = float(self.grid.wall_distance(np.array(x), np.array(y))) - reach
        px, py = np.array([x]), np.array([y])
        for other in self.snippet.keyframes[k].nodes:
            category, pose = self.categories[other.id], self.poses[k][other.id]
            if other.id in (node_id, bed) or category.kind == "item":
                continue
            if category.is_character:
                out = min(out, float(np.hypot(pose[X] - x, pose[Y] - y)) - 2 * reach - self.clearance)
                continue
            shape = geo.pose_shape(geo.LocalShape.from_footprint(category.footprint), pose)
            out = min(out, float(geo.distance_xy(shape, px, py)[0]) - reach)
        return out

    def _in_and_out_of_bed(self, k: int, own: dict[str, _Motion], rises: dict[str, np.ndarray],
                           lies: dict[str, np.ndarray], problems: list) -> list:
        """Getting up before the walk and lying down after it: who gets out of bed first sits up and stands
        beside it while everyone else waits where keyframe k has them (the walks were planned from beside the
        bed, all starting together); who gets into bed walks to beside it, then lies down. Returns the walks'
        problems at their samples after the wait."""
        wait = self.bed_frames if rises else 0
        for i, motion in list(own.items()):
            if i in rises:
                own[i] = _chain(self._bed_motion(self.poses[k][i], rises[i], 1.0, 0.0, "getting up"), motion)
            elif wait:
                own[i] = _delayed(motion, wait)
        for i, beside in lies.items():
            if i in own:
                own[i] = _chain(own[i], self._bed_motion(beside, self.poses[k + 1][i], 0.0, 1.0, "lying down"))
        for i in set(rises) | set(lies):
            if i in own:
                _stand_between(own[i])
        return [(who, kind, why, j + wait, others) for who, kind, why, j, others in problems]

    def _bed_motion(self, start: np.ndarray, end: np.ndarray, before: float, after: float, label: str) -> _Motion:
        """Getting up (``before`` 1, ``after`` 0) or lying down (0 to 1) between a pose on the bed and one beside
        it, over ``bed_frames`` samples: the body swings round and tips up (or back) as it moves, eased."""
        n = self.bed_frames
        poses, phase, recline = [start.copy()], [None], [None]
        turn = shortest_turn(float(start[YAW]), float(end[YAW]))
        for j in range(1, n + 1):
            w = float(_ease(j / n))
            pose = start.copy()
            pose[[X, Y, Z]] = start[[X, Y, Z]] + w * (end[[X, Y, Z]] - start[[X, Y, Z]])
            pose[YAW] = start[YAW] + w * turn
            pose[HEAD] = start[HEAD] + w * (end[HEAD] - start[HEAD])
            poses.append(pose)
            phase.append(label if j < n else None)
            recline.append(before + w * (after - before) if j < n else None)
        poses[-1] = end.copy()
        return _Motion(poses, [False] * (n + 1), phase=phase, recline=recline)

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
        if node_id in own and not (in_a and in_b):  # a character walking out of the room or into it
            entry = _postured(self._comes_or_goes(own[node_id], n, pa, pb, label_a, label_b), own[node_id])
            segment.tracks[node_id] = entry
            return entry
        if not (in_a and in_b):
            pose = a[node_id] if in_a else b[node_id]
            placement = pa if in_a else pb
            holder = placement.parent
            parent = None
            if holder is not None and (holder in a) != (holder in b) and (holder in a) == in_a:
                if holder in own and placement.anchor in ("hand", "position"):
                    parent = self._resolve(k, holder, segment, own)
                elif placement.anchor in ("top", "surface") and not self.categories[holder].is_character:
                    # on a tray that comes or goes in someone's hands: with it, where it is seen on the way
                    parent = self._resolve(k, holder, segment, own)
                    parent = parent if any(parent.visible[1:n]) else None
            if parent is not None:
                # held (or worn) by a character that leaves or arrives, or on what it carries: comes and goes with it
                rel = relative_pose((a if in_a else b)[holder], pose)
                label = label_a if in_a else label_b
                shown = list(parent.visible)
                entry = _Entry([compose_pose(parent.poses[j], rel) for j in range(n + 1)], shown,
                               [label if v else "absent" for v in shown],
                               [holder if v else None for v in shown],
                               [placement.anchor if v else None for v in shown])
                segment.tracks[node_id] = entry
                return entry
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
            entry = _postured(_Entry(poses, [True] * (n + 1), labels, parent_ids, anchor_ids), motion)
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


    def _comes_or_goes(self, motion: _Motion, n: int, pa: _Placement, pb: _Placement, label_a: str,
                       label_b: str) -> _Entry:
        """The samples of a character that walks out (seen until it reaches the edge) or in (seen from
        when it enters): its keyframe's label and placement at its end of the walk, walking between."""
        pad = n + 1 - len(motion.poses)
        poses = motion.poses + [motion.poses[-1]] * pad
        moving = motion.moving + [False] * pad
        shown = motion.visible + [motion.after] * pad
        started = any(moving)
        first_move = moving.index(True) if started else 0
        last_move = len(moving) - 1 - moving[::-1].index(True) if started else n
        labels, parents, anchors = [], [], []
        for j in range(n + 1):
            if not shown[j]:
                labels.append("absent")
                parents.append(None)
                anchors.append(None)
            elif j < first_move:
                labels.append(label_a)
                parents.append(pa.parent)
                anchors.append(pa.anchor)
            elif j <= last_move:
                labels.append("walking")
                parents.append(None)
                anchors.append(None)
            else:
                labels.append(label_b)
                parents.append(pb.parent)
                anchors.append(pb.anchor)
        return _Entry(poses, shown, labels, parents, anchors)


@dataclass
class _Motion:
    poses: list[np.ndarray]  # from the start pose to the end pose, one per sample
    moving: list[bool]
    path: np.ndarray | None = None
    visible: list[bool] | None = None  # None: there all along
    after: bool = True  # there after its last sample (False: a leaver, gone)
    # getting up or lying down: per sample the label it has then (None: as any motion's) and how far it is
    # laid down (None: as its placement says); None for a motion with neither
    phase: list[str | None] | None = None
    recline: list[float | None] | None = None

    @property
    def positions(self) -> np.ndarray:
        return np.array([p[:2] for p in self.poses])


def _postured(entry: _Entry, motion: _Motion) -> _Entry:
    """An entry with what a motion in or out of bed says of its samples: the label while it gets up, stands
    beside the bed or lies down (hanging on nothing then), and how far it is laid down."""
    if motion.phase is None:
        return entry
    n = len(entry.poses)
    phase = motion.phase + [motion.phase[-1]] * (n - len(motion.phase))
    recline = motion.recline + [motion.recline[-1]] * (n - len(motion.recline))
    for j, label in enumerate(phase[:n]):
        if label is not None and entry.visible[j]:
            entry.labels[j], entry.parents[j], entry.anchors[j] = label, None, None
    entry.recline = recline[:n]
    return entry


def _chain(first: _Motion, then: _Motion) -> _Motion:
    """One motion after the other (``then`` starts where ``first`` ends)."""
    def joined(a, b, default):
        if a is None and b is None:
            return None
        a = a if a is not None else [default] * len(first.poses)
        b = b if b is not None else [default] * len(then.poses)
        return a + b[1:]

    visible = joined(first.visible, then.visible, True)
    return _Motion(first.poses + then.poses[1:], first.moving + then.moving[1:],
                   then.path if then.path is not None else first.path, visible, then.after,
                   joined(first.phase, then.phase, None), joined(first.recline, then.recline, None))


def _delayed(motion: _Motion, samples: int) -> _Motion:
    """The motion after ``samples`` samples of waiting at its start (there or not, as at its start)."""
    wait = _Motion([motion.poses[0].copy() for _ in range(samples + 1)], [False] * (samples + 1),
                   visible=None if motion.visible is None else [motion.visible[0]] * (samples + 1))
    return _chain(wait, motion)


def _stand_between(motion: _Motion) -> None:
    """Label ``standing`` what a motion in or out of bed does beside the bed: from getting up to the first step
    (or to its end), and from the last step to lying down, so that the samples there hang on no bed."""
    n = len(motion.poses)
    phase = motion.phase if motion.phase is not None else [None] * n
    moving = motion.moving
    steps = [j for j in range(n) if moving[j]]
    first, last = (steps[0], steps[-1]) if steps else (n, -1)
    ups = [j for j in range(n) if phase[j] == "getting up"]
    downs = [j for j in range(n) if phase[j] == "lying down"]
    if ups:
        for j in range(ups[-1] + 1, first if steps else (downs[0] if downs else n)):
            phase[j] = "standing"
    if downs:
        for j in range(max(last + 1, ups[-1] + 1 if ups else 0), downs[0]):
            phase[j] = "standing"
    motion.phase = phase
    if motion.recline is None:
        motion.recline = [None] * n


@dataclass
class _Entry:
    poses: list[np.ndarray]  # samples 0..frames: sample 0 is keyframe k's pose, the last keyframe k + 1's
    visible: list[bool]
    labels: list[str]
    parents: list[str | None]
    anchors: list[str | None]
    recline: list[float | None] | None = None  # how far laid down (None: as the anchor says, 1 for `lie`)


class _Segment:
    def __init__(self, frames: int):
        self.frames = frames
        self.tracks: dict[str, _Entry] = {}
        self.problems: list[tuple[str, str, str, int, tuple[str, ...]]] = []
