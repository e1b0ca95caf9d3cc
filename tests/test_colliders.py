"""Band colliders against hand-computed overlaps (section 6.2.2's 3D stage)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver.colliders import BOX, CIRCLE, BandPairs, footprint_row, passage_cost


def pairs(shape_a, shape_b):
    one = np.array([0], dtype=np.intp)
    return BandPairs(one, one, one + 1, np.array([shape_a], float), np.array([shape_b], float))


def state(pose_a, pose_b):
    s = np.zeros((1, 1, 2, 5))
    s[0, 0, 0, [0, 1, 2, 3]] = pose_a
    s[0, 0, 1, [0, 1, 2, 3]] = pose_b
    return s


BOX_1 = (BOX, 0, 0, 0.5, 0.5, 0.0, 1.0)  # a 1 m cube
CIRCLE_R = (CIRCLE, 0, 0, 0.3, 0.3, 0.0, 1.0)


@pytest.mark.parametrize("x, expected", [(0.8, 0.2), (1.0, 0.0), (1.5, 0.0), (0.0, 1.0)])
def test_axis_aligned_boxes(x, expected):
    depth = pairs(BOX_1, BOX_1).penetration(state((0, 0, 0, 0), (x, 0, 0, 0)))
    assert depth[0, 0] == pytest.approx(expected)


def test_a_turned_box_reaches_further():
    # turned by 45 degrees, the second cube's corner reaches sqrt(2)/2 from its centre
    depth = pairs(BOX_1, BOX_1).penetration(state((0, 0, 0, 0), (1.1, 0, 0, math.pi / 4)))
    assert depth[0, 0] == pytest.approx(0.5 + math.sqrt(2) / 2 - 1.1)


@pytest.mark.parametrize("where, expected", [((0.7, 0.0), 0.1), ((0.9, 0.0), 0.0),
                                             ((0.6, 0.6), 0.3 - math.hypot(0.1, 0.1)), ((0.0, 0.0), 0.8)])
def test_box_and_circle(where, expected):
    depth = pairs(BOX_1, CIRCLE_R).penetration(state((0, 0, 0, 0), (*where, 0, 0)))
    assert depth[0, 0] == pytest.approx(max(expected, 0.0))
    flipped = pairs(CIRCLE_R, BOX_1).penetration(state((*where, 0, 0), (0, 0, 0, 0)))
    assert flipped[0, 0] == pytest.approx(depth[0, 0])


def test_bands_at_different_heights_never_collide():
    low = (BOX, 0, 0, 0.5, 0.5, 0.0, 0.6)
    high = (BOX, 0, 0, 0.5, 0.5, 0.7, 0.75)
    assert pairs(low, high).penetration(state((0, 0, 0, 0), (0.1, 0, 0, 0)))[0, 0] == 0.0
    # lifted by its base height (an item on a table), the low band meets the high one
    assert pairs(low, high).penetration(state((0, 0, 0.5, 0), (0.1, 0, 0, 0)))[0, 0] > 0


def test_offsets_turn_with_the_instance():
    legs = (CIRCLE, 0.3, 0.0, 0.1, 0.1, 0.0, 0.6)  # 0.3 m ahead of the owner
    post = (CIRCLE, 0.0, 0.0, 0.1, 0.1, 0.0, 2.0)
    facing_it = pairs(legs, post).penetration(state((0, 0, 0, 0), (0.35, 0, 0, 0)))
    facing_away = pairs(legs, post).penetration(state((0, 0, 0, math.pi), (0.35, 0, 0, 0)))
    assert facing_it[0, 0] == pytest.approx(0.15) and facing_away[0, 0] == 0.0


def test_floor_pairs_are_footprints_at_every_height():
    """The 2D stage's colliders: a 2 x 0.8 m desk is its box, not its bounding circle (1.08 m)."""
    from dsl.geometry import Footprint

    class Desk:
        footprint = Footprint("box", size=(0.8, 2.0))

    class Person:
        footprint = Footprint("circle", radius=0.25)

    one = np.array([0], dtype=np.intp)
    floor = BandPairs(one, one, one + 1, np.array([footprint_row(Desk)]), np.array([footprint_row(Person)]),
                      np.zeros(1, dtype=bool))
    behind = floor.penetration(state((0, 0, 0, 0), (-0.7, 0.0, 0.9, 0)))  # 0.3 m behind, whatever its height
    assert behind[0, 0] == pytest.approx(0.0)
    assert floor.penetration(state((0, 0, 0, 0), (-0.5, 0.0, 0, 0)))[0, 0] == pytest.approx(0.15)
    assert floor.penetration(state((0, 0, 0, math.pi / 2), (-0.7, 0.0, 0, 0)))[0, 0] == pytest.approx(0.55)




def test_passage_cost_is_zero_closed_or_wide_and_peaks_half_way():
    gaps = np.linspace(-0.2, 0.8, 101)
    cost = passage_cost(gaps, 0.5)
    assert np.all(cost[(gaps <= 0) | (gaps >= 0.5)] == 0.0)
    inside = (gaps > 0) & (gaps < 0.5)
    assert np.all(cost[inside] > 0) and np.allclose(cost[inside], np.minimum(gaps, 0.5 - gaps)[inside])
    assert cost.max() == pytest.approx(0.25)


def _shapely(row, x, y, yaw):
    from shapely import affinity
    from shapely.geometry import Point, box
    kind, ox, oy, hx, hy = row[:5]
    shape = Point(ox, oy).buffer(hx, 256) if kind == CIRCLE else box(ox - hx, oy - hy, ox + hx, oy + hy)
    return affinity.translate(affinity.rotate(shape, yaw, origin=(0, 0), use_radians=True), x, y)


size = st.floats(0.05, 0.8)
place = st.floats(-1.5, 1.5)
turn = st.floats(-math.pi, math.pi)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([BOX, CIRCLE]), st.sampled_from([BOX, CIRCLE]), size, size, size, size, place, place, turn,
       place, place, turn)
def test_a_passage_pair_costs_the_passage_of_the_gap_between_the_footprints(ka, kb, ha, wa, hb, wb, xa, ya, ta, xb,
                                                                             yb, tb):
    """Whatever the shapes and poses: the passage cost of the shapely distance between the two footprints (0 where
    they overlap), so a pair is free exactly when closed or at least the width apart."""
    row_a = (ka, 0.0, 0.0, ha, ha if ka == CIRCLE else wa, -np.inf, np.inf)
    row_b = (kb, 0.1, 0.0, hb, hb if kb == CIRCLE else wb, -np.inf, np.inf)
    one = np.array([0], dtype=np.intp)
    pair = BandPairs(one, one, one + 1, np.array([row_a]), np.array([row_b]), np.zeros(1, bool), widths=[0.5])
    cost = pair.penetration(state((xa, ya, 0, ta), (xb, yb, 0, tb)))[0, 0]
    gap = _shapely(row_a, xa, ya, ta).distance(_shapely(row_b, xb, yb, tb))
    assert cost == pytest.approx(float(passage_cost(gap, 0.5)), abs=2e-4)


@pytest.mark.parametrize("spread", [1.0, 6.0])
def test_the_broad_phase_and_the_near_entries_alone_give_the_bits_of_every_pair_computed(monkeypatch, spread):
    """Many pairs of every shape combination (offsets, compared heights, rests on a top, passages) in a batch of
    states, some near and most far: the depths with the broad phase, computed for the near (pair, state) entries
    alone or for the near pairs in every state, are bit for bit those of every pair in every state."""
    from solver import colliders

    rng = np.random.default_rng(7)
    n_pairs, frames, instances, B = 120, 3, 12, 24
    kinds = rng.integers(0, 2, size=(n_pairs, 2))

    def rows(kind):
        r = rng.uniform(0.1, 0.6, size=(len(kind), 2))
        lo = rng.choice([0.0, 0.4, 0.7], size=len(kind))
        offset = rng.choice([0.0, 0.2], size=len(kind)), rng.choice([0.0, -0.1], size=len(kind))
        return np.column_stack([kind, *offset, r[:, 0], np.where(kind == CIRCLE, r[:, 0], r[:, 1]), lo, lo + 0.5])
    f = rng.integers(0, frames, n_pairs)
    a = rng.integers(0, instances // 2, n_pairs)
    b = a + rng.integers(1, instances // 2, n_pairs)
    rests = np.where(rng.random((n_pairs, 1)) < 0.2, 0.7, np.nan)
    widths = np.where(rng.random(n_pairs) < 0.15, 0.6, 0.0)
    pairs = BandPairs(f, a, b, rows(kinds[:, 0]), rows(kinds[:, 1]), rng.random(n_pairs) < 0.5, rests, widths=widths)
    s = np.zeros((B, frames, instances, 5))
    s[..., 0:2] = rng.uniform(-spread, spread, size=(B, frames, instances, 2))
    s[..., 2] = rng.choice([0.0, 0.7], size=(B, frames, instances))
    s[..., 3] = rng.uniform(-math.pi, math.pi, size=(B, frames, instances))
    whole = np.concatenate([part._depth(part._reader(s)[0], *part._reader(s)[1:], None).T for part in pairs.parts],
                           axis=1)
    assert np.count_nonzero(whole) and np.count_nonzero(whole) < whole.size  # some pairs meet, not all
    for sparse in (10**18, 1):  # the near pairs in every state; the near (pair, state) entries alone
        monkeypatch.setattr(colliders, "_SPARSE", sparse)
        got = pairs.penetration(s)
        assert got.shape == whole.shape and np.array_equal(got, whole) and not np.signbit(got).any()


def test_a_part_taken_from_a_larger_one_is_indexed_as_one_built_from_its_pairs():
    """``take`` works out a subset's pose rows and pairs of rows from the larger part's (``_index_within``): the same
    arrays, in the same order, as indexing the subset's pairs afresh (``_index``), for subsets small and large."""
    rng = np.random.default_rng(5)
    n_pairs, frames, instances = 300, 4, 30
    kind = rng.integers(0, 2, size=(n_pairs, 2))
    shape = [np.column_stack([k, rng.uniform(-0.2, 0.2, n_pairs), np.zeros(n_pairs), rng.uniform(0.1, 0.5, n_pairs),
                              rng.uniform(0.1, 0.5, n_pairs), np.zeros(n_pairs), np.ones(n_pairs)]) for k in kind.T]
    a = rng.integers(0, instances - 1, n_pairs)
    b = np.minimum(a + 1 + rng.integers(0, 5, n_pairs), instances - 1)
    pairs = BandPairs(rng.integers(0, frames, n_pairs), a, b, *shape)
    fields = ("row_frames", "row_instances", "in_a", "in_b", "pair_a", "pair_b", "row_pair", "pair_reach2")
    for part in pairs.parts:
        for size in (1, 3, len(part.frames) // 2, len(part.frames)):
            at = np.sort(rng.choice(len(part.frames), size=size, replace=False))
            taken = part.take(at)
            fresh = part.take(at)
            fresh._index()
            for name in fields + ("checked", "resting", "offset_a", "offset_b", "turn_a", "turn_b"):
                got, want = getattr(taken, name), getattr(fresh, name)
                assert np.array_equal(got, want) and np.asarray(got).dtype.kind == np.asarray(want).dtype.kind, name
