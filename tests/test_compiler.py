"""The constraint compiler: Eq. 6 and Eq. 7 against hand-computed values, implicit constraints, attachments,
compile-time checks of keyframes against the spec, grouping and batch evaluation."""

import math

import numpy as np
import pytest

from constraints.compiler import CompileError, compile_constraints, orientation_cost, position_cost
from dsl.spec import load_spec, parse_spec
from snippet.errors import UserError
from snippet.io import read_snippet
from snippet.model import KeyframeDescription
from snippet.state import HEAD, YAW, X, Y

LAB = parse_spec("""\
format: activity-snippets/spec
version: 1
venue: lab
nodes:
  person: {kind: character, roles: [staff]}
  guest: {kind: character}
  desk: {kind: furniture, footprint: {box: [1.0, 0.6]}, tops: {top: {height: 0.75}}}
  stool: {kind: furniture, roles: [seating], footprint: {circle: 0.2}, seat: {height: 0.45}}
  cup: {kind: item, footprint: {circle: 0.05}}
edges:
  near:
    reverse: near of
    templates:
      - {kind: position, name: close, D: 0.4, d: 'dist(u.position, v.position)'}
  far:
    reverse: far of
    templates:
      - {kind: position, name: relaxed, D: 0.4, lambda: 2, weight: 3, d: 'dist(u.position, v.position)'}
  face:
    reverse: faced by
    when: u is character
    templates:
      - {kind: orientation, name: body, s: 'dot(u.forward, dir(u.position, v.position))'}
  look at:
    reverse: looked at by
    when: u is character
    templates:
      - {kind: orientation, name: head, s: 'dot(u.head_forward, dir(u.head, v.position))'}
  sit on:
    reverse: sat on by
    when: u is character and v is seating
    templates:
      - {kind: attachment, parent: v, anchor: seat}
      - {kind: orientation, name: same way, auxiliary: true, s: 'dot(u.forward, v.forward)'}
  hold:
    reverse: held by
    when: u is character and v is item
    templates:
      - {kind: attachment, parent: u, anchor: hand}
  above:
    reverse: below
    when: u is item and v is desk
    templates:
      - {kind: attachment, parent: v, anchor: top, free: true}
  carry:
    reverse: carried by
    templates:
      - {kind: attachment, parent: u, anchor: position}
  walking: {self: true}
implicit:
  - {name: just put down, when: 'u is character and had(hold) and not has(hold)', add: near}
  - {name: about to pick up, when: 'u is character and will(hold) and not has(hold)', add: near}
""", "lab.yaml")

NODES = [("p", "person"), ("g", "guest"), ("d", "desk"), ("s", "stool"), ("c", "cup")]


def frame(*edges, nodes=NODES):
    return KeyframeDescription.build(nodes, edges)


def compiled_for(*frames, spec=LAB):
    return compile_constraints(spec, frames)


def put(compiled, state, node_id, x=0.0, y=0.0, yaw=0.0, head=0.0, frame=None, batch=None):
    """Place an instance in (some or all) keyframes and batch entries of ``state``."""
    i = compiled.instances.index(node_id)
    frames = slice(None) if frame is None else frame
    batches = slice(None) if batch is None else batch
    state[batches, frames, i, X] = x
    state[batches, frames, i, Y] = y
    state[batches, frames, i, YAW] = yaw
    state[batches, frames, i, HEAD] = head


def group_of(compiled, edge, template):
    (group,) = [g for g in compiled.groups if g.template.edge == edge and g.template.name == template]
    return group


# -- Eq. 6 and Eq. 7 ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("d, D, lam, expected", [
    (1.0, 0.4, 1.0, 1 - math.exp(-0.6)),
    (1.0, 0.4, 2.0, 1 - math.exp(-0.2)),
    (0.4, 0.4, 1.0, 0.0),  # on the target distance: satisfied
    (0.3, 0.4, 1.0, 0.0),  # closer: satisfied, never negative
    (0.7, 0.4, 2.0, 0.0),  # relaxed: λD = 0.8
    (5.0, 0.0, 1.0, 1 - math.exp(-5.0)),
    (1e6, 0.4, 1.0, 1.0),  # far away: approaches 1, no overflow
    (-1e6, 0.4, 1.0, 0.0),
])
def test_eq6_position_cost(d, D, lam, expected):
    assert float(position_cost(d, D, lam)) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("degrees, expected", [(0, 0.0), (60, 0.25), (90, 0.5), (120, 0.75), (180, 1.0)])
def test_eq7_orientation_cost(degrees, expected):
    s = math.cos(math.radians(degrees))
    assert float(orientation_cost(s)) == pytest.approx(expected, abs=1e-12)


def test_eq7_clips_the_suitability():
    assert float(orientation_cost(1.5)) == 0.0 and float(orientation_cost(-3.0)) == 1.0


def test_compiled_position_cost_matches_eq6():
    compiled = compiled_for(frame(("p", "g", "near"), ("p", "c", "far")))
    state = compiled.zero_state(4)
    put(compiled, state, "p", 0.0, 0.0)
    for b, distance in enumerate([0.2, 0.4, 1.0, 2.5]):
        put(compiled, state, "g", distance, 0.0, batch=b)
        put(compiled, state, "c", 0.0, distance, batch=b)
    near = group_of(compiled, "near", "close").costs(state)[:, 0]
    expected = [0.0, 0.0, 1 - math.exp(0.4 - 1.0), 1 - math.exp(0.4 - 2.5)]
    np.testing.assert_allclose(near, expected, atol=1e-12)
    # λ = 2 from the spec, and the weight 3 in the weighted total
    far = group_of(compiled, "far", "relaxed")
    expected_far = [0.0, 0.0, 1 - math.exp(0.8 - 1.0), 1 - math.exp(0.8 - 2.5)]
    np.testing.assert_allclose(far.costs(state)[:, 0], expected_far, atol=1e-12)
    np.testing.assert_allclose(far.cost(state), 3 * np.array(expected_far), atol=1e-12)
    # a λ given at evaluation overrides the template's (progressive relaxation, section 6.2)
    np.testing.assert_allclose(far.costs(state, lam=1.0)[:, 0], expected, atol=1e-12)
    np.testing.assert_allclose(compiled.cost(state), np.array(expected) + 3 * np.array(expected_far), atol=1e-12)


@pytest.mark.parametrize("degrees, expected", [(0, 0.0), (90, 0.5), (180, 1.0), (-90, 0.5), (45, 0.5 - 0.5 ** 1.5)])
def test_compiled_orientation_cost_matches_eq7(degrees, expected):
    compiled = compiled_for(frame(("p", "d", "face"), ("g", "d", "look at")))
    state = compiled.zero_state()
    put(compiled, state, "d", 2.0, 0.0)
    # the body turned away from the desk by the angle
    put(compiled, state, "p", 0.0, 0.0, yaw=math.radians(degrees))
    # the head turned by the angle, the body facing the desk: the head point stays on the line to the desk
    put(compiled, state, "g", 0.0, 0.0, yaw=0.0, head=math.radians(degrees))
    body = group_of(compiled, "face", "body").costs(state)[0, 0]
    head = group_of(compiled, "look at", "head").costs(state)[0, 0]
    assert body == pytest.approx(expected, abs=1e-12)
    assert head == pytest.approx(expected, abs=1e-12)


def test_a_head_turned_back_towards_the_target_is_satisfied():
    compiled = compiled_for(frame(("g", "d", "look at")))
    state = compiled.zero_state()
    put(compiled, state, "d", 0.0, 3.0)
    put(compiled, state, "g", 0.0, 0.0, yaw=math.pi, head=-math.pi / 2)  # body faces -x, head turned to +y
    # the head point sits 0.05 m ahead of the body, so the direction to the desk is slightly off +y
    expected_s = 3.0 / math.hypot(0.05, 3.0)
    assert group_of(compiled, "look at", "head").costs(state)[0, 0] == pytest.approx((1 - expected_s) / 2)


# -- implicit constraints (section 6.1.1) --------------------------------------------------------------------


def test_implicit_constraints_appear_exactly_in_the_right_frames():
    frames = [
        frame(("p", "c", "hold")),          # 0: holds the cup
        frame(("c", "d", "above")),         # 1: just put it down
        frame(("c", "d", "above")),         # 2: nothing
        frame(("c", "d", "above")),         # 3: about to pick it up
        frame(("p", "c", "hold")),          # 4: holds it again
        frame(),                            # 5: just put down (the cup vanished from the desk too)
    ]
    compiled = compiled_for(*frames)
    implicit = sorted((c.frame, c.u, c.v, c.edge, c.implicit) for c in compiled.constraints if c.implicit)
    assert implicit == [(1, "p", "c", "near", "just put down"), (3, "p", "c", "near", "about to pick up"),
                        (5, "p", "c", "near", "just put down")]


def test_an_implicit_constraint_is_not_added_twice():
    frames = [frame(("p", "c", "hold")), frame(("p", "c", "near"))]  # put down, and explicitly near it
    compiled = compiled_for(*frames)
    near = [c for c in compiled.constraints if c.edge == "near" and c.frame == 1]
    assert [(c.u, c.v, c.implicit) for c in near] == [("p", "c", None)]


def test_implicit_constraints_in_the_take_orders_example():
    snippet = read_snippet("examples/take-orders.json")
    compiled = compile_constraints(load_spec("specs/restaurant.yaml"), snippet.keyframes)
    implicit = {(c.frame, c.u, c.v, c.implicit) for c in compiled.constraints
                if c.implicit in ("just put down", "about to pick up")}
    # derived from the file: every (frame, holder, item) with hold before and not now, or hold next and not now
    expected = set()
    frames = snippet.keyframes
    for k, g in enumerate(frames):
        for u, v in {(u, v) for f in frames for u, v, c in f.interactions() if c == "hold"}:
            if u not in g or v not in g or g.has(u, v, "hold"):
                continue
            if k > 0 and frames[k - 1].has(u, v, "hold"):
                expected.add((k, u, v, "just put down"))
            elif k + 1 < len(frames) and frames[k + 1].has(u, v, "hold"):
                expected.add((k, u, v, "about to pick up"))
    assert implicit == expected and expected
    # and through a sitter ("via: sit on"): each occupied chair is at the side of the table its sitter is at
    seats = {(c.frame, c.u, c.v) for c in compiled.constraints if c.implicit == "the seat faces the table"}
    assert seats == {(k, chair, table) for k, f in enumerate(frames) for who, chair, c in f.interactions()
                     if c == "sit on" for w, table, e in f.interactions() if w == who and e == "on the side of"}
    assert len(seats) == 2 * len(frames)


# -- attachments (section 6.1.3) ----------------------------------------------------------------------------


def test_attachments_are_listed_with_child_parent_anchor_and_free():
    compiled = compiled_for(frame(("g", "s", "sit on"), ("p", "c", "hold")), frame(("c", "d", "above")))
    rows = sorted((a.frame, a.child, a.parent, a.anchor, a.free, a.edge) for a in compiled.attachments)
    assert rows == [(0, "c", "p", "hand", False, "hold"), (0, "g", "s", "seat", False, "sit on"),
                    (1, "c", "d", "top", True, "above")]
    # attachments are hard links, not costs; the auxiliary orientation of sit on is a cost, and so is the
    # implicit contact after the cup was put down
    assert sorted((c.frame, c.edge, c.template, c.implicit) for c in compiled.constraints) == [
        (0, "sit on", "same way", None), (1, "near", "close", "just put down")]
    assert group_of(compiled, "sit on", "same way").template.auxiliary


def test_a_child_attached_to_two_parents():
    with pytest.raises(CompileError) as info:
        compiled_for(frame(("p", "c", "hold"), ("g", "c", "hold")))
    assert info.value.where == "$.keyframes[0].edges[1] (p -> c, 'hold')"  # the second link, named
    assert info.value.edge == (0, "p", "c", "hold")
    assert "'c' is attached to both 'g' (hold) and 'p' (hold)" in info.value.message
    with pytest.raises(CompileError, match=r"'c' is attached to both 'd' \(above\) and 'p' \(hold\) in one keyframe"):
        compiled_for(frame(), frame(("p", "c", "hold"), ("c", "d", "above")))


def test_one_parent_twice_in_one_keyframe_is_fine():
    # different edge categories may link the same child to the same parent
    compiled = compiled_for(frame(("p", "c", "hold"), ("p", "c", "carry")))
    assert {(a.child, a.parent) for a in compiled.attachments} == {("c", "p")}


def test_an_attachment_cycle():
    with pytest.raises(CompileError) as info:
        compiled_for(frame(), frame(("p", "g", "carry"), ("g", "p", "carry")))
    assert info.value.where == "$.keyframes[1].edges" and "attachments form a cycle" in info.value.message
    with pytest.raises(CompileError, match="cycle"):
        compiled_for(frame(("p", "g", "carry"), ("g", "c", "carry"), ("c", "p", "carry")))
    # a chain is not a cycle
    compiled = compiled_for(frame(("p", "g", "carry"), ("g", "c", "carry")))
    assert len(compiled.attachments) == 2


# -- keyframes checked against the spec ---------------------------------------------------------------------


def compile_error(*frames) -> CompileError:
    with pytest.raises(CompileError) as info:
        compiled_for(*frames)
    assert isinstance(info.value, UserError)
    assert str(info.value) == f"{info.value.where}: {info.value.message}"
    return info.value


def test_an_unknown_node_category():
    e = compile_error(frame(), frame(nodes=NODES[:2] + [("x", "tabel")]))
    assert e.where == "$.keyframes[1].nodes[2]"
    assert e.message == "node 'x': unknown category 'tabel' in venue 'lab'; valid: 'cup', 'desk', 'guest', " \
                        "'person', 'stool'"
    e = compile_error(frame(nodes=[("x", "persn")]))
    assert e.message.endswith("did you mean 'person'?")


def test_an_unknown_edge_category():
    e = compile_error(frame(("p", "g", "nera")))
    assert e.where == "$.keyframes[0].edges[0] (p -> g, 'nera')" and e.edge == (0, "p", "g", "nera")
    assert e.message == "unknown edge category 'nera'; did you mean 'near'?"


def test_a_status_on_an_interaction_edge():
    e = compile_error(frame(("p", "g", "walking")))
    assert e.where == "$.keyframes[0].edges[0] (p -> g, 'walking')"
    assert e.message == "'walking' is a status and only goes on a self edge (p -> p)"


def test_an_interaction_on_a_self_edge():
    e = compile_error(frame(("p", "p", "walking")), frame(("p", "p", "near")))
    assert e.where == "$.keyframes[1].edges[0] (p -> p, 'near')"
    assert e.message == "'near' is an interaction and cannot be a self edge"


def test_an_edge_outside_the_categorys_when():
    e = compile_error(frame(("p", "d", "sit on")))
    assert e.where == "$.keyframes[0].edges[0] (p -> d, 'sit on')"
    assert e.message == ("the spec does not allow 'sit on' from a 'person' to a 'desk' "
                         "(when: u is character and v is seating)")
    assert "'hold'" in compile_error(frame(("c", "p", "hold"))).message


def test_an_empty_sequence():
    with pytest.raises(CompileError) as info:
        compile_constraints(LAB, [])
    assert info.value.where == "$.keyframes" and info.value.message == "the keyframe sequence is empty"


def test_a_node_that_changes_category():
    e = compile_error(frame(), frame(nodes=[("p", "guest")]))
    assert e.where == "$.keyframes[1].nodes[0]"
    assert e.message == "node 'p' is a 'guest' here but a 'person' in an earlier keyframe"


# -- grouping and batch evaluation --------------------------------------------------------------------------

CROWD = [("p1", "person"), ("p2", "person"), ("g1", "guest"), ("g2", "guest"), ("d", "desk"), ("c", "cup")]


def crowd_frames():
    return [frame(("p1", "d", "near"), ("p2", "d", "near"), ("g1", "d", "near"), ("p1", "g1", "face"), nodes=CROWD),
            frame(("p1", "d", "near"), ("g2", "d", "near"), ("p2", "c", "near"), ("g2", "g1", "face"), nodes=CROWD)]


def test_one_group_per_template_and_category_pair():
    compiled = compiled_for(*crowd_frames())
    groups = {(g.template.edge, g.template.name, g.u_category.name, g.v_category.name):
              sorted((c.frame, c.u, c.v) for c in g.instances) for g in compiled.groups}
    assert groups == {
        ("near", "close", "person", "desk"): [(0, "p1", "d"), (0, "p2", "d"), (1, "p1", "d")],
        ("near", "close", "guest", "desk"): [(0, "g1", "d"), (1, "g2", "d")],
        ("near", "close", "person", "cup"): [(1, "p2", "c")],
        ("face", "body", "person", "guest"): [(0, "p1", "g1")],
        ("face", "body", "guest", "guest"): [(1, "g2", "g1")],
    }
    assert len(compiled.constraints) == 8


def random_state(compiled, batch, seed=0):
    rng = np.random.default_rng(seed)
    state = compiled.zero_state(batch)
    state[..., X:Y + 1] = rng.uniform(-3, 3, size=state[..., X:Y + 1].shape)
    state[..., YAW] = rng.uniform(-math.pi, math.pi, size=state[..., YAW].shape)
    state[..., HEAD] = rng.uniform(-1, 1, size=state[..., HEAD].shape)
    return state


def test_batch_evaluation_shapes():
    compiled = compiled_for(*crowd_frames())
    state = random_state(compiled, 7)
    assert state.shape == (7, 2, len(CROWD), 5)
    assert compiled.cost(state).shape == (7,)
    for group in compiled.groups:
        assert group.values(state).shape == (7, len(group.instances))
        assert group.costs(state).shape == (7, len(group.instances))
        assert group.cost(state).shape == (7,)
        assert np.all((group.costs(state) >= 0) & (group.costs(state) <= 1))


def test_batch_evaluation_equals_one_state_at_a_time():
    compiled = compiled_for(*crowd_frames())
    state = random_state(compiled, 16, seed=3)
    together = compiled.cost(state)
    alone = np.array([compiled.cost(state[b:b + 1])[0] for b in range(16)])
    np.testing.assert_allclose(together, alone, rtol=1e-12, atol=1e-12)
    # a strided view of the same states gives the same costs
    wide = np.zeros((16, 2, len(CROWD), 9))
    wide[..., :5] = state
    np.testing.assert_allclose(compiled.cost(wide[..., :5]), together, rtol=1e-12, atol=1e-12)
    for group in compiled.groups:
        np.testing.assert_allclose(group.costs(wide[..., :5]), group.costs(state), rtol=1e-12, atol=1e-12)


def test_the_total_is_the_weighted_sum_of_the_instances():
    compiled = compiled_for(*crowd_frames(), frame(("p1", "c", "far"), nodes=CROWD))
    state = random_state(compiled, 5, seed=1)
    by_hand = sum(g.template.weight * g.costs(state).sum(axis=1) for g in compiled.groups)
    np.testing.assert_allclose(compiled.cost(state), by_hand, rtol=1e-12)
    positions_only = sum(g.cost(state) for g in compiled.groups if g.kind == "position")
    np.testing.assert_allclose(compiled.cost(state, kinds=("position",)), positions_only, rtol=1e-12)


def test_the_report_lists_every_instance():
    compiled = compiled_for(*crowd_frames())
    state = compiled.zero_state()[0]
    put(compiled, state[None], "d", 0.0, 0.0)
    put(compiled, state[None], "p1", 0.3, 0.0)  # within 0.4 of the desk's centre
    put(compiled, state[None], "p2", 2.0, 0.0)
    rows = {(c.frame, c.u, c.v, c.edge): (cost, ok) for c, cost, ok in compiled.report(state)}
    assert len(rows) == len(compiled.constraints)
    assert rows[(0, "p1", "d", "near")] == (0.0, True)
    cost, ok = rows[(0, "p2", "d", "near")]
    assert cost == pytest.approx(1 - math.exp(0.4 - 2.0)) and not ok


def test_instances_and_presence():
    frames = [frame(nodes=[("p", "person"), ("c", "cup")]), frame(nodes=[("g", "guest"), ("p", "person")])]
    compiled = compiled_for(*frames)
    assert compiled.instances == ["p", "c", "g"]
    assert [c.name for c in compiled.categories] == ["person", "cup", "guest"]
    assert compiled.present.tolist() == [[True, True, False], [True, False, True]]
    assert compiled.n_frames == 2 and compiled.zero_state(3).shape == (3, 2, 3, 5)


# -- at least: a relation that must not hold -------------------------------------------------------------------

APART = parse_spec("""\
format: activity-snippets/spec
version: 1
venue: apart
nodes:
  person: {kind: character}
  table: {kind: furniture, footprint: {box: [0.8, 0.8]}}
edges:
  not next to:
    reverse: not next to by
    templates:
      - {name: apart, kind: position, D: 0.5, d: 'dist(u.position, v.boundary)', at least: true, tolerance: 0.05}
      - {name: near, kind: position, D: 0.5, d: 'dist(u.position, v.boundary)'}
""", "apart.yaml")


def test_an_at_least_template_is_met_away_and_costs_more_the_nearer_u_comes():
    from constraints.compiler import separation_cost
    from constraints.testing import costs, place
    # the table's edge at x = 0.4: d = x - 0.4 outside, 0 inside
    got = {x: costs(APART, "not next to", place("person", x, 0.0), place("table")) for x in (2.0, 0.9, 0.7, 0.5, 0.0)}
    assert got[2.0] == {"apart": 0.0, "near": pytest.approx(1 - math.exp(0.5 - 1.6))}
    assert got[0.9]["apart"] == 0.0 and got[0.9]["near"] == 0.0  # d = 0.5: both exactly on their bound
    assert got[0.7]["apart"] == pytest.approx(1 - math.exp(0.3 - 0.5)) and got[0.7]["near"] == 0.0
    assert got[0.0]["apart"] == pytest.approx(1 - math.exp(-0.5))
    assert 0.0 < got[0.7]["apart"] < got[0.5]["apart"] < got[0.0]["apart"]
    # λ relaxes it: the bound is D / λ
    assert costs(APART, "not next to", place("person", 0.7, 0.0), place("table"), lam=2.0)["apart"] == 0.0
    assert float(separation_cost(0.1, 0.5, lam=2.0)) == pytest.approx(1 - math.exp(0.1 - 0.25))


def test_an_at_least_template_is_met_within_its_tolerance():
    frame = KeyframeDescription.build([("p", "person"), ("t", "table")], [("p", "t", "not next to")])
    compiled = compile_constraints(APART, [frame])
    state = compiled.zero_state(1)[0]
    for x, met in ((0.86, True), (0.84, False)):  # 0.46 and 0.44 m from the edge: 0.05 m short is the limit
        state[0, compiled.instances.index("p"), X] = x
        report = {c.template: ok for c, _, ok in compiled.report(state)}
        assert report["apart"] is met


def test_at_least_takes_a_positive_D_and_only_position_templates():
    text = APART.document.text
    with pytest.raises(UserError, match=r"apart.yaml:11:42: .*D: with 'at least: true'.*D > 0"):
        parse_spec(text.replace("D: 0.5, d: 'dist(u.position, v.boundary)', at least", "D: 0, d: 'dist(u.position, "
                                "v.boundary)', at least"), "apart.yaml")
    with pytest.raises(UserError, match=r"an orientation template takes no 'at least'"):
        parse_spec(text.replace("{name: near, kind: position, D: 0.5, d: 'dist(u.position, v.boundary)'}",
                                "{name: near, kind: orientation, s: '1', at least: true}"), "apart.yaml")
