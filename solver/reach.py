"""Whether the characters who walk between two keyframes can get from one pose to the other.

The solver places every keyframe on its own terms (constraints, colliders); nothing in its cost says that a
waiter standing at a table can get there. In a crowded room it may put one in a pocket: between a table, two
chairs and the wall, where every way in is narrower than a torso. The keyframes are met, but the animation
(:mod:`app.animation`) then has to squeeze the walk through a chair, and ``snippet check`` rightly fails it
(``walker-collision``, ``walker-clearance``). :func:`unreachable` finds such walks after a solve, so that the
pipeline can solve again what put them there (:func:`solver.pipeline.instantiate`).

A walker is a character standing in both keyframes of a transition (attached to nothing: not seated, not lying,
not held) whose position changes. Its obstacles are what stays put over the transition and what the check
measures a walk against: every furniture band that shares heights with one of the walker's bands, inflated by
that band's reach (a torso passes over a seat, the knees do not), the torso circle of every character present
and still at both ends (a seated guest, one standing by), inflated by the walker's torso, and the room's walls
(the walker's position keeps its reach inside, as the solver's bounds do). Characters that walk too are not
obstacles: they make way in time, which the animation plans. An obstacle that either end already reaches into
(a waiter standing right at the table's edge) is inflated only as far as it leaves both ends clear: the check
asks only that a walk go no deeper than the keyframes it joins. The walk is possible when both ends are in one
4-connected component of the free cells of a grid over the room (``resolution`` metres; a cell is blocked when
its centre is nearer an obstacle than the inflation less the check's tolerance: a way that squeezes 1.6 cm past
a chair's back is no way, as the check sees it).

Deterministic and cheap: a few hundred small array operations per transition, one labelling per walk; and none
where the straight way between the two ends keeps clear of every inflated obstacle and of the walls by two cells
(the cells that way crosses are then free, and they join its ends).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np

from constraints.compiler import CompiledConstraints
from snippet.state import YAW, X, Y, Z
from solver.beside import Beside, second_core
from solver.colliders import CIRCLE, band_rows

RESOLUTION = 0.02  # metres per grid cell
SPLIT_FROM = 8  # transitions from which a second process judges half of them, where a second core is free
STILL = 1e-3  # metres: a character that moves less than this over a transition stands still
MOVES = 0.01  # metres: a walker's position changes by more than this
TOLERANCE = 0.01  # metres: how much deeper than at its ends a walk may go (the check's tolerance)


@dataclass(frozen=True)
class Blocked:
    """A walk that no way keeps clear: ``instance`` (an index into ``compiled.instances``) from keyframe ``frame``
    to ``frame + 1``."""

    frame: int
    instance: int


def _torso(category) -> tuple[float, float, float, float, float]:
    """(offset x, offset y, radius, low, high) of a character's torso band: the one named ``torso``, else its widest
    (as ``snippet check`` takes it); a box band as its bounding circle."""
    bands = list(category.bands)
    named = [b for b in bands if b.name == "torso"]
    band = named[0] if named else max(bands, key=lambda b: b.footprint.bounding_radius())
    fp = band.footprint
    if fp.shape == "circle":
        return (*fp.offset, fp.radius, band.low, band.high)
    cx, cy = fp.centroid()
    return cx, cy, max(np.hypot(px - cx, py - cy) for px, py in fp.polygon()), band.low, band.high


def _reaches(rows) -> list[tuple[float, float, float]]:
    """(reach from the position, low, high) of each band row (:func:`solver.colliders.band_rows`)."""
    out = []
    for kind, ox, oy, hx, hy, low, high in rows:
        size = hx if kind == CIRCLE else float(np.hypot(hx, hy))
        out.append((float(np.hypot(ox, oy)) + size, low, high))
    return out


class _Grid:
    def __init__(self, compiled: CompiledConstraints, resolution: float):
        x0, y0, x1, y1 = compiled.spec.room.bounds
        self.x0, self.y0, self.resolution = x0, y0, resolution
        self.nx, self.ny = max(int(np.ceil((x1 - x0) / resolution)), 1), max(int(np.ceil((y1 - y0) / resolution)), 1)
        self.xs = x0 + (np.arange(self.nx) + 0.5) * resolution
        self.ys = y0 + (np.arange(self.ny) + 0.5) * resolution
        self.bounds = (x0, y0, x1, y1)
        room = compiled.spec.room
        self.floor = np.ones((self.nx, self.ny), dtype=bool)
        self.shaped = room.shaped
        if room.shaped:  # an outline's notches are no floor
            from shapely import contains_xy
            from shapely.geometry import Polygon

            gx, gy = np.meshgrid(self.xs, self.ys, indexing="ij")
            self.floor = contains_xy(Polygon(room.outline()), gx, gy)

    def cell(self, x: float, y: float) -> tuple[int, int]:
        return (min(max(int((x - self.x0) / self.resolution), 0), self.nx - 1),
                min(max(int((y - self.y0) / self.resolution), 0), self.ny - 1))

    def window(self, x: float, y: float, reach: float):
        """The index ranges of the cells whose centres lie within ``reach`` of (x, y) along both axes."""
        i0, i1 = np.searchsorted(self.xs, [x - reach, x + reach])
        j0, j1 = np.searchsorted(self.ys, [y - reach, y + reach])
        return slice(int(i0), int(i1)), slice(int(j0), int(j1))


def _distance(grid: _Grid, window, shape, pose) -> np.ndarray:
    """Distances from the centres of the cells in ``window`` to a band footprint ``shape`` (a band row) posed at
    ``pose`` (x, y, yaw): 0 inside it."""
    kind, ox, oy, hx, hy = shape[:5]
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    cx, cy = x + c * ox - s * oy, y + s * ox + c * oy
    dx = grid.xs[window[0]][:, None] - cx
    dy = grid.ys[window[1]][None, :] - cy
    if kind == CIRCLE:
        return np.maximum(np.hypot(dx, dy) - hx, 0.0)
    lx, ly = np.abs(c * dx + s * dy) - hx, np.abs(-s * dx + c * dy) - hy
    return np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))


def _segment_distance(shape, pose, a: tuple[float, float], b: tuple[float, float]) -> float:
    """The least distance from the segment a-b to a band footprint ``shape`` posed at ``pose``: 0 where they meet."""
    kind, ox, oy, hx, hy = shape[:5]
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    cx, cy = x + c * ox - s * oy, y + s * ox + c * oy
    # the segment in the footprint's own frame
    (ax, ay), (bx, by) = ((c * (px - cx) + s * (py - cy), -s * (px - cx) + c * (py - cy)) for px, py in (a, b))
    if kind == CIRCLE:
        return max(_to_segment(0.0, 0.0, ax, ay, bx, by) - hx, 0.0)
    if _crosses_box(ax, ay, bx, by, hx, hy):
        return 0.0
    ends = min(float(np.hypot(max(abs(px) - hx, 0.0), max(abs(py) - hy, 0.0))) for px, py in ((ax, ay), (bx, by)))
    corners = min(_to_segment(u * hx, v * hy, ax, ay, bx, by) for u in (-1.0, 1.0) for v in (-1.0, 1.0))
    return min(ends, corners)


def _to_segment(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    dx, dy = bx - ax, by - ay
    length = dx * dx + dy * dy
    t = 0.0 if length <= 0.0 else min(max(((px - ax) * dx + (py - ay) * dy) / length, 0.0), 1.0)
    return float(np.hypot(px - (ax + t * dx), py - (ay + t * dy)))


def _crosses_box(ax: float, ay: float, bx: float, by: float, hx: float, hy: float) -> bool:
    """Whether the segment a-b meets the box [-hx, hx] x [-hy, hy] (Liang-Barsky clipping)."""
    t0, t1 = 0.0, 1.0
    for p, q in ((-(bx - ax), ax + hx), (bx - ax, hx - ax), (-(by - ay), ay + hy), (by - ay, hy - ay)):
        if p == 0.0:
            if q < 0.0:
                return False
            continue
        t = q / p
        if p < 0.0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return False
    return True


def _point_distance(shape, pose, px: float, py: float) -> float:
    kind, ox, oy, hx, hy = shape[:5]
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    dx, dy = px - (x + c * ox - s * oy), py - (y + s * ox + c * oy)
    if kind == CIRCLE:
        return max(float(np.hypot(dx, dy)) - hx, 0.0)
    lx, ly = abs(c * dx + s * dy) - hx, abs(-s * dx + c * dy) - hy
    return float(np.hypot(max(lx, 0.0), max(ly, 0.0)))


def unreachable(compiled: CompiledConstraints, state: np.ndarray, resolution: float = RESOLUTION) -> list[Blocked]:
    """The walks of ``state`` ``(F, N, 5)`` (a solved snippet) that no way keeps clear of what stays put (see the
    module's docstring), in keyframe and instance order. Each transition is judged on its own: where a second core
    is free and there are at least :data:`SPLIT_FROM` transitions, a forked process judges the later half of them
    while this one judges the earlier (:mod:`solver.beside`), with the same verdicts."""
    F = state.shape[0]
    if F - 1 >= SPLIT_FROM and second_core():
        half = F // 2
        later = Beside(partial(_unreachable, compiled, state, resolution, half, F - 1), True)
        return _unreachable(compiled, state, resolution, 0, half) + later.result()
    return _unreachable(compiled, state, resolution, 0, F - 1)


def _unreachable(compiled: CompiledConstraints, state: np.ndarray, resolution: float, first: int,
                 last: int) -> list[Blocked]:
    """:func:`unreachable` of the transitions from keyframe ``first`` to ``last`` (the walks from keyframe k to k + 1
    for k in ``range(first, last)``)."""
    if first >= last:
        return []
    N = state.shape[1]
    cats = compiled.categories
    attached = {(a.frame, compiled.instances.index(a.child)) for a in compiled.attachments} if compiled.attachments \
        else set()
    grid: _Grid | None = None
    out: list[Blocked] = []
    for k in range(first, last):
        both = compiled.present[k] & compiled.present[k + 1]
        moved = np.hypot(*(state[k + 1, :, :2] - state[k, :, :2]).T)
        walkers = [i for i in range(N) if both[i] and cats[i].is_character and (k, i) not in attached
                   and (k + 1, i) not in attached and moved[i] > MOVES]
        if not walkers:
            continue
        if grid is None:
            grid = _Grid(compiled, resolution)
        # what stays put: furniture bands, the torsos of the characters still at both ends
        bands = []  # (band row, pose (x, y, yaw), world low, world high, own index)
        torsos = []  # (centre x, centre y, radius, world low, world high, own index)
        for i in np.flatnonzero(both).tolist():
            if cats[i].kind == "furniture":
                pose = (float(state[k, i, X]), float(state[k, i, Y]), float(state[k, i, YAW]))
                z = float(state[k, i, Z])
                bands += [(row, pose, z + row[5], z + row[6], i) for row in band_rows(compiled.category(k, i))]
            elif cats[i].is_character and moved[i] < STILL and i not in walkers:
                ox, oy, radius, low, high = _torso(compiled.category(k, i))
                x, y, yaw, z = (float(state[k, i, c]) for c in (X, Y, YAW, Z))
                c, s = np.cos(yaw), np.sin(yaw)
                torsos.append((x + c * ox - s * oy, y + s * ox + c * oy, radius, z + low, z + high, i))
        for i in walkers:
            out += [Blocked(k, i)] if not _walkable(grid, compiled, state, k, i, bands, torsos) else []
    return out


def _walkable(grid: _Grid, compiled, state, k: int, i: int, bands, torsos) -> bool:
    category = compiled.category(k, i)
    own = _reaches(band_rows(category))
    ox, oy, torso, t_low, t_high = _torso(category)
    ends = [(float(state[f, i, X]), float(state[f, i, Y])) for f in (k, k + 1)]
    base = float(state[k, i, Z])
    blocked = np.zeros((grid.nx, grid.ny), dtype=bool)
    slack = TOLERANCE
    obstacles = []  # (shape row, pose, inflation)
    for row, pose, low, high, _ in bands:
        reach = max((r for r, lo, hi in own if min(base + hi, high) - max(base + lo, low) > 1e-3), default=None)
        if reach is not None:
            obstacles.append((row, pose, reach))
    for x, y, radius, low, high, _ in torsos:
        if min(base + t_high, high) - max(base + t_low, low) > 1e-3:
            obstacles.append(((CIRCLE, 0.0, 0.0, radius, radius), (x, y, 0.0), torso + float(np.hypot(ox, oy))))
    inflated = []
    for shape, pose, inflation in obstacles:
        # no deeper than either end already is: the ends' own distance bounds the inflation
        near = min(_point_distance(shape, pose, px, py) for px, py in ends)
        inflation = min(inflation, near) - slack
        if inflation > 0:
            inflated.append((shape, pose, inflation))
    reach = max(r for r, _, _ in own)
    x0, y0, x1, y1 = grid.bounds
    margin = reach - slack
    clear = 2.0 * grid.resolution  # the cells the straight way crosses have their centres this near it, and less
    if not grid.shaped and all(x0 + margin + clear <= px <= x1 - margin - clear
                               and y0 + margin + clear <= py <= y1 - margin - clear for px, py in ends) \
            and all(_segment_distance(shape, pose, *ends) >= inflation + clear for shape, pose, inflation in inflated):
        return True  # the straight way is clear
    for shape, pose, inflation in inflated:
        window = grid.window(pose[0], pose[1], inflation + shape[3] + shape[4] + float(np.hypot(shape[1], shape[2])))
        blocked[window] |= _distance(grid, window, shape, pose) < inflation
    # the walls: the position keeps the walker's reach inside the room (as the solver's bounds do), less the slack
    blocked[(grid.xs < x0 + margin) | (grid.xs > x1 - margin), :] = True
    blocked[:, (grid.ys < y0 + margin) | (grid.ys > y1 - margin)] = True
    blocked |= ~grid.floor
    a, b = grid.cell(*ends[0]), grid.cell(*ends[1])
    blocked[a] = blocked[b] = False
    return connected(~blocked, a, b)


def connected(free: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Whether cells ``a`` and ``b`` of the boolean grid ``free`` ``(nx, ny)`` are in one 4-connected component of
    its true cells (what a labelling says, as ``scipy.ndimage.label``'s default structure does; without scipy,
    which takes 0.3 s to import): the free runs of each row, joined where runs of neighbouring rows share a
    column, by union-find."""
    if not (free[a] and free[b]):
        return False
    nx, ny = free.shape
    width = ny + 1
    edges = np.diff(np.pad(free.astype(np.int8), ((0, 0), (1, 1))), axis=1)
    rows, starts = np.nonzero(edges == 1)  # row by row, left to right: each run's first cell and one past its last
    _, stops = np.nonzero(edges == -1)
    start_keys, stop_keys = rows * width + starts, rows * width + stops
    # the runs of the next row that share a column with each run: a contiguous range of them
    lo = np.searchsorted(stop_keys, (rows + 1) * width + starts, side="right")
    hi = np.searchsorted(start_keys, (rows + 1) * width + stops, side="left")
    parent = list(range(len(rows)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i
    for run, (first, last) in enumerate(zip(lo.tolist(), hi.tolist(), strict=True)):
        for other in range(first, last):
            x, y = find(run), find(other)
            if x != y:
                parent[max(x, y)] = min(x, y)

    def run_of(cell: tuple[int, int]) -> int:
        return int(np.searchsorted(start_keys, cell[0] * width + cell[1] + 1, side="left")) - 1
    return find(run_of(a)) == find(run_of(b))
