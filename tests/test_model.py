"""The shared data model (section 4): keyframe descriptions, poses, snippets."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from snippet.model import (
    CharacterPose,
    Edge,
    KeyframeDescription,
    Node,
    ObjectPose,
    Snippet,
    wrap_angle,
)


def frame(edges=(), nodes=(("w", "waiter"), ("c", "customer"), ("t", "table"), ("m", "menu"))):
    return KeyframeDescription.build(nodes, edges)


# -- edges --------------------------------------------------------------------------------------------------


def test_several_categories_between_one_pair_are_one_edge():
    g = frame([("w", "t", "on the side of"), ("c", "m", "hold"), ("w", "t", "look at"), ("c", "m", {"look at"})])
    assert len(g.edges) == 2
    assert g.edge("w", "t").categories == {"on the side of", "look at"}
    assert g.edge("c", "m").categories == {"hold", "look at"}
    assert g.has("w", "t", "look at") and not g.has("t", "w", "look at")
    # direction matters: (t, w) is another pair
    assert g.edge("t", "w") is None


def test_merging_keeps_fixed_when_any_part_is_fixed():
    g = KeyframeDescription((Node("w", "waiter"), Node("t", "table")),
                            (Edge("w", "t", frozenset({"look at"})),
                             Edge("w", "t", frozenset({"on the side of"}), True)))
    assert g.edge("w", "t").fixed is True
    assert g.edge("w", "t").categories == {"look at", "on the side of"}


def test_edges_are_sorted_so_equal_graphs_compare_equal():
    a = frame([("w", "t", "look at"), ("c", "m", "hold")])
    b = frame([("c", "m", "hold"), ("w", "t", "look at")])
    assert a == b
    assert [(e.source, e.target) for e in a.edges] == [("c", "m"), ("w", "t")]


def test_an_edge_needs_a_category():
    with pytest.raises(ValueError, match="no category"):
        Edge("w", "t", frozenset())


def test_an_edge_to_a_missing_node_is_refused():
    with pytest.raises(ValueError, match="missing node 'ghost'"):
        frame([("w", "ghost", "look at")])
    with pytest.raises(ValueError, match="missing node 'ghost'"):
        frame([("ghost", "w", "look at")])


def test_duplicate_node_ids_are_refused():
    with pytest.raises(ValueError, match="node id 'w' appears twice"):
        KeyframeDescription.build([("w", "waiter"), ("t", "table"), ("w", "customer")])


# -- statuses -----------------------------------------------------------------------------------------------


def test_statuses_are_self_edges():
    g = frame([("w", "w", "walking"), ("w", "w", "standing"), ("w", "t", "look at")])
    assert g.statuses("w") == {"walking", "standing"}
    assert g.statuses("c") == frozenset()
    assert g.edge("w", "w").is_self and not g.edge("w", "t").is_self


def test_interactions_leave_out_self_edges_in_a_stable_order():
    g = frame([("w", "w", "walking"), ("w", "t", "on the side of"), ("c", "m", "hold"), ("w", "t", "look at")])
    assert list(g.interactions()) == [("c", "m", "hold"), ("w", "t", "look at"), ("w", "t", "on the side of")]


# -- fixed flags, structure ------------------------------------------------------------------------------


def test_fixed_flags_are_kept():
    g = KeyframeDescription.build([("w", "waiter", True), ("t", "table")], [("w", "t", "look at", True)])
    assert g.node("w").fixed and not g.node("t").fixed
    assert g.edge("w", "t").fixed


def test_structure_ignores_the_order_nodes_are_listed_in():
    a = frame([("w", "t", "look at")])
    b = frame([("w", "t", "look at")], nodes=(("m", "menu"), ("t", "table"), ("c", "customer"), ("w", "waiter")))
    assert a != b  # node order differs
    assert a.structure() == b.structure()
    assert a.structure() != frame([("w", "t", "on the side of")]).structure()


@given(st.lists(st.tuples(st.sampled_from("abcd"), st.sampled_from("abcd"),
                          st.sampled_from(["look at", "hold", "talk to", "walking"])), max_size=12))
def test_build_keeps_every_edge_category_given_and_nothing_else(edges):
    g = KeyframeDescription.build([(n, "waiter") for n in "abcd"], edges)
    assert len({(e.source, e.target) for e in g.edges}) == len(g.edges)  # one edge per ordered pair
    # every (source, target, category) given is still there, and nothing else
    assert {(s, t, c) for s, t, c in edges} == {(e.source, e.target, c) for e in g.edges for c in e.categories}


# -- poses and snippets -------------------------------------------------------------------------------------


def test_poses_keep_their_yaws():
    pose = CharacterPose((1.0, 2.0, 0.0), body=math.pi / 2, head=-math.pi / 4)
    assert (pose.body, pose.head) == (math.pi / 2, -math.pi / 4)
    assert ObjectPose((0.0, 0.0, 0.75), 1.0).orientation == 1.0


@given(st.floats(min_value=-1e4, max_value=1e4, allow_nan=False))
def test_wrap_angle_lands_in_the_half_open_interval(theta):
    wrapped = wrap_angle(theta)
    assert -math.pi < wrapped <= math.pi
    turns = (theta - wrapped) / (2 * math.pi)
    assert turns == pytest.approx(round(turns), abs=1e-6)


def test_snippet_checks_one_pose_set_per_keyframe():
    g = frame()
    with pytest.raises(ValueError, match="1 pose sets for 2 keyframes"):
        Snippet("take orders", "restaurant", (g, g), poses=({},))


def test_instance_ids_in_order_of_first_appearance():
    first = KeyframeDescription.build([("t", "table"), ("w", "waiter")])
    second = KeyframeDescription.build([("m", "menu"), ("w", "waiter"), ("c", "customer")])
    snippet = Snippet("serve", "restaurant", [first, second])
    assert snippet.instance_ids == ["t", "w", "m", "c"]
    assert isinstance(snippet.keyframes, tuple)
