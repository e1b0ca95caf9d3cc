"""What a solved keyframe obeys (docs/spec-language.md, "What a solved keyframe obeys"): collisions between
siblings and with held items, two hands, the whole footprint on its top, stacking on an item, facing a
corner, seats that face the table themselves, heads at rest, per-template tolerances; and the solved
reference problems pass the independent checker (app/check.py) on their keyframes."""

import math

import numpy as np
import pytest

from constraints.compiler import compile_constraints
from constraints.testing import costs, place
from dsl.errors import SpecError
from dsl.spec import load_spec, parse_spec
from snippet.io import read_snippet
from snippet.model import KeyframeDescription
from snippet.resources import reference_problems
from snippet.state import HEAD, YAW, X, Y, Z
from solver.pipeline import instantiate
from solver.problem import STAGE_3D, Problem

RESTAURANT = "specs/restaurant.yaml"
KITCHEN = "specs/kitchen.yaml"
TABLE = [("table", "table")]


def solve_problem(spec, *frames):
    compiled = compile_constraints(load_spec(spec), [KeyframeDescription.build(*f) for f in frames])
    return compiled, Problem(compiled)


def colliding_pairs(problem, frame=0):
    """The instance pairs with 3D collider band pairs in a keyframe, by name."""
    names = problem.compiled.instances
    return {tuple(sorted((names[a], names[b]))) for part in problem.band_pairs.parts
            for k, a, b in zip(part.frames, part.a, part.b, strict=True) if k == frame}


def put(problem, params, instance, frame=0, **values):
    var = problem.variables[problem.var_of[frame, problem.index[instance]]]
    for role, value in values.items():
        params[:, var.params[role]] = value


# -- collisions --------------------------------------------------------------------------------------------


def test_two_plates_on_one_table_collide():
    _, problem = solve_problem(RESTAURANT, (TABLE + [("p1", "plate"), ("p2", "plate")],
                                            [("p1", "table", "above"), ("p2", "table", "above")]))
    assert ("p1", "p2") in colliding_pairs(problem)
    assert ("p1", "table") not in colliding_pairs(problem)  # each rests on it
    params = np.zeros((2, problem.dim))
    put(problem, params, "p1", sx=0.0, sy=0.0)
    put(problem, params, "p2", sx=0.0, sy=0.0)
    params[1, problem.variables[problem.var_of[0, problem.index["p2"]]].params["sy"]] = 1.0  # 34 cm along
    depth = problem.collision_depth(problem.decode(params), STAGE_3D).max(axis=1)
    assert depth[0] == pytest.approx(0.26) and depth[1] == 0.0


def test_three_onions_in_one_pot_lie_side_by_side():
    compiled, problem = solve_problem(KITCHEN, ([("pot", "pot")] + [(f"o{i}", "onion") for i in range(3)],
                                                [(f"o{i}", "pot", "inside") for i in range(3)]))
    assert {("o0", "o1"), ("o0", "o2"), ("o1", "o2")} <= colliding_pairs(problem)
    assert all(problem.variables[problem.var_of[0, problem.index[f"o{i}"]]].kind == "surface" for i in range(3))
    result = instantiate(compiled, seed=0, iterations=600)
    assert not result.collisions and result.satisfied == result.total
    state = result.snippet.poses[0]
    centres = [np.array(state[f"o{i}"].position[:2]) for i in range(3)]
    pot = np.array(state["pot"].position[:2])
    assert min(np.linalg.norm(a - b) for i, a in enumerate(centres) for b in centres[i + 1:]) >= 0.1 - 0.01
    assert max(np.linalg.norm(c - pot) for c in centres) + 0.05 <= 0.16 + 1e-9  # wholly in the pot


def test_what_mixes_in_a_bowl_may_overlap():
    # the mixer's bowl shares: four ingredients that cannot lie side by side in it (a 0.14 m bowl) go in
    ingredients = [("c", "chocolate"), ("h", "honeycomb"), ("f", "flour"), ("e", "egg")]
    compiled, problem = solve_problem(KITCHEN, ([("mixer", "mixer")] + ingredients,
                                                [(i, "mixer", "inside") for i, _ in ingredients]))
    assert not {pair for pair in colliding_pairs(problem) if "mixer" not in pair}
    result = instantiate(compiled, seed=0, iterations=600)
    assert not result.collisions and result.satisfied == result.total
    # in a pot, which does not share, two onions collide
    _, pot = solve_problem(KITCHEN, ([("pot", "pot"), ("a", "onion"), ("b", "onion")],
                                     [("a", "pot", "inside"), ("b", "pot", "inside")]))
    assert ("a", "b") in colliding_pairs(pot)


def test_a_held_plate_collides_with_a_guest_but_not_with_its_holder():
    _, problem = solve_problem(RESTAURANT, (TABLE + [("w", "waitress"), ("p", "plate"), ("c", "customer"),
                                                     ("s", "chair")],
                                            [("w", "p", "hold"), ("c", "s", "sit on")]))
    pairs = colliding_pairs(problem)
    assert ("c", "p") in pairs and ("p", "w") not in pairs  # (the chair: its back ends below the hand)
    assert ("c", "s") not in pairs  # the sitter and its seat


def test_two_held_items_take_the_two_hands_and_keep_them():
    cast = TABLE + [("w", "waiter"), ("a", "plate"), ("b", "plate")]
    frames = [(cast, [("w", "a", "hold"), ("w", "b", "hold")]), (cast, [("a", "table", "above"), ("w", "b", "hold")]),
              (cast, [("w", "a", "hold"), ("w", "b", "hold")])]
    compiled, problem = solve_problem(RESTAURANT, *frames)
    hands = {(a.frame, a.child): a.hand for a in compiled.attachments if a.anchor == "hand"}
    assert hands == {(0, "a"): 0, (0, "b"): 1, (1, "b"): 1, (2, "a"): 0, (2, "b"): 1}
    assert ("a", "b") in colliding_pairs(problem)
    params = problem.random_params(np.random.default_rng(0), 4, STAGE_3D)
    state = problem.decode(params)
    waiter = compiled.categories[problem.index["w"]]
    for item, hand in (("a", waiter.hands[0]), ("b", waiter.hands[1])):
        w, i = state[:, 0, problem.index["w"]], state[:, 0, problem.index[item]]
        c, s = np.cos(w[:, YAW]), np.sin(w[:, YAW])
        ox, oy = hand.offset
        np.testing.assert_allclose(i[:, X], w[:, X] + c * ox - s * oy)
        np.testing.assert_allclose(i[:, Y], w[:, Y] + s * ox + c * oy)
        np.testing.assert_allclose(i[:, Z], w[:, Z] + hand.height)
    # 30 cm apart, two 13 cm plates do not touch
    a, b = state[:, 0, problem.index["a"]], state[:, 0, problem.index["b"]]
    assert np.allclose(np.hypot(a[:, X] - b[:, X], a[:, Y] - b[:, Y]), 0.3)


def test_menus_stack_in_one_hand():
    compiled, problem = solve_problem(RESTAURANT, (TABLE + [("w", "waiter"), ("m1", "menu"), ("m2", "menu")],
                                                   [("w", "m1", "hold"), ("w", "m2", "hold")]))
    assert {a.hand for a in compiled.attachments} == {0}
    assert ("m1", "m2") not in colliding_pairs(problem)
    _, apart = solve_problem(RESTAURANT, (TABLE + [("m1", "menu"), ("m2", "menu")],
                                          [("m1", "table", "above"), ("m2", "table", "above")]))
    assert ("m1", "m2") in colliding_pairs(apart)  # on a table they lie side by side


def test_hands_in_the_spec():
    spec = load_spec(RESTAURANT)
    waiter = spec.categories["waiter"]
    assert waiter.hands[1].offset == (0.3, 0.15) and waiter.hand.offset == waiter.hands[0].offset == (0.3, -0.15)
    head = "format: activity-snippets/spec\nversion: 1\nvenue: demo\n"
    one = parse_spec(head + "characters: {hand: {height: 0.9, offset: [0.2, -0.1]}}\nnodes: {a: {kind: character}}\n"
                     "edges: {e: {reverse: f}}\n")
    assert [h.offset for h in one.categories["a"].hands] == [(0.2, -0.1), (0.2, 0.1)]  # the mirror image
    with pytest.raises(SpecError, match="only characters have a head and hands"):
        parse_spec(head + "nodes: {t: {kind: furniture, footprint: {circle: 1}, hands: [{height: 1}]}}\n"
                   "edges: {e: {reverse: f}}\n")
    with pytest.raises(SpecError, match="only items stack"):
        parse_spec(head + "nodes: {t: {kind: furniture, footprint: {circle: 1}, stacks: true}}\n"
                   "edges: {e: {reverse: f}}\n")


# -- support and stacking ----------------------------------------------------------------------------------


def test_above_keeps_the_whole_plate_on_the_table():
    """Zero exactly while the 13 cm disc lies on the 0.8 x 1.2 m top, then 1 - exp(-overhang)."""
    table = place("table")
    previous = -1.0
    for x in np.linspace(0.0, 0.7, 36):
        got = costs(RESTAURANT, "above", place("plate", x, 0.0, z=0.75), table)["position"]
        overhang = max(x + 0.13 - 0.4, 0.0)
        assert got == pytest.approx(1 - math.exp(-overhang), abs=1e-12)
        assert (got == 0.0) == (x <= 0.27 + 1e-12)
        assert got >= previous
        previous = got
    # a menu (0.3 x 0.22 box) turned on the table's corner: its farthest corner counts
    menu = costs(RESTAURANT, "above", place("menu", 0.3, 0.5, z=0.75, facing=math.pi / 4), table)["position"]
    reach = 0.5 * math.hypot(0.3, 0.22)  # the box's half diagonal, at 45 degrees plus its own angle
    corner = (0.3 + reach * math.cos(math.pi / 4 + math.atan2(0.22, 0.3)),
              0.5 + reach * math.sin(math.pi / 4 + math.atan2(0.22, 0.3)))
    assert menu >= 1 - math.exp(-math.hypot(max(corner[0] - 0.4, 0), max(corner[1] - 0.6, 0))) - 1e-12 > 0


def test_inside_keeps_an_onion_in_the_pot_and_a_soup_on_its_dish():
    pot, dish = place("pot"), place("dish", z=0.9)
    assert costs(KITCHEN, "inside", place("onion", 0.1, 0.0, z=0.95), pot)["within the pot"] == 0.0
    assert costs(KITCHEN, "inside", place("onion", 0.12, 0.0, z=0.95), pot)["within the pot"] == pytest.approx(
        1 - math.exp(-0.01))
    assert costs(KITCHEN, "inside", place("soup", 0.02, 0.0, z=0.93), dish)["within the dish"] == 0.0
    assert costs(KITCHEN, "inside", place("soup", 0.05, 0.0, z=0.93), dish)["within the dish"] > 0.0


@pytest.mark.parametrize("spec, top, items", [
    (RESTAURANT, ("table", "table"), ["plate", "menu", "wine glass", "menu"]),
    (KITCHEN, ("pot", "pot"), ["onion", "onion", "tomato"]),
    ("specs/reception.yaml", ("desk", "desk"), ["bag", "documents"]),  # 0.35 and 0.3 m long, a 0.3 m upper top
])
def test_items_on_a_top_lie_wholly_on_it_whatever_the_parameters(spec, top, items):
    """The solver's placement keeps the footprint of an item on its top by construction: its centre within
    the top's box shrunk by its extent, at a turn at which it fits (the nearest to its own)."""
    edge = "inside" if top[1] == "pot" else "above"
    ids = [f"i{n}" for n in range(len(items))]
    compiled, problem = solve_problem(spec, ([top] + list(zip(ids, items, strict=True)),
                                             [(i, top[0], edge) for i in ids]))
    params = problem.random_params(np.random.default_rng(5), 64, STAGE_3D)
    state = problem.decode(params)
    for group in compiled.groups:
        if "overhang" in repr(group.expression) and group.template.kind == "position":
            assert group.values(state).max() <= 1e-9, group.template.key
    # a loose bag (no edge: no constraint turns it) lies square to the desk, the way it fits
    if top[0] == "desk":
        _, loose = solve_problem(spec, ([top, ("bag", "bag")], []))
        var = loose.variables[loose.var_of[0, loose.index["bag"]]]
        assert var.kind == "surface" and "yaw" not in var.params
        turned = loose.decode(loose.random_params(np.random.default_rng(2), 16, STAGE_3D))[:, 0, loose.index["bag"]]
        assert np.allclose(np.abs(np.sin(turned[:, YAW])), 1.0)  # along the desk's length


def test_a_soup_in_a_dish_lies_on_the_dish():
    compiled, problem = solve_problem(KITCHEN, ([("window", "serving window"), ("dish", "dish"), ("soup", "soup")],
                                                [("dish", "window", "above"), ("soup", "dish", "inside")]))
    state = problem.decode(problem.random_params(np.random.default_rng(1), 8, STAGE_3D))
    soup, dish = state[:, 0, problem.index["soup"]], state[:, 0, problem.index["dish"]]
    np.testing.assert_allclose(soup[:, Z], dish[:, Z] + compiled.categories[problem.index["dish"]].height)
    np.testing.assert_allclose(soup[:, :2], dish[:, :2])
    assert np.allclose(dish[:, Z], 1.0)


# -- orientation -------------------------------------------------------------------------------------------


def test_a_corner_is_faced_as_a_corner():
    """The issue's case: diagonally off the table's corner, facing past the table cost 0 (the first of the
    two sides won); now facing the corner does, and the cost turns continuously around the corner."""
    table = place("table")
    facing_past, facing_corner = (costs(RESTAURANT, "on the side of", place("customer", 0.41, 0.95, facing=f),
                                        table)["orientation"] for f in (math.pi, -math.pi / 2))
    assert facing_past > 0.48 and facing_corner < 1e-3
    for a in np.linspace(0.0, math.pi / 2, 13):  # around the corner (0.4, 0.6), facing it: met
        x, y = 0.4 + 0.3 * math.cos(a), 0.6 + 0.3 * math.sin(a)
        assert costs(RESTAURANT, "on the side of", place("customer", x, y, facing=a + math.pi),
                     table)["orientation"] == pytest.approx(0.0, abs=1e-12)
    # facing straight at -y from the same places: the cost grows smoothly from the side to the other side
    values = [costs(RESTAURANT, "on the side of", place("customer", 0.4 + 0.3 * math.cos(a),
                                                        0.6 + 0.3 * math.sin(a), facing=-math.pi / 2),
                    table)["orientation"] for a in np.linspace(0.0, math.pi / 2, 13)]
    assert all(b <= a + 1e-12 for a, b in zip(values, values[1:], strict=False)) and values[0] == pytest.approx(0.5)


def test_an_occupied_chair_faces_the_table_by_its_own_rule():
    frame = (TABLE + [("c", "customer"), ("s", "chair")], [("c", "s", "sit on"), ("c", "table", "on the side of")])
    compiled, _ = solve_problem(RESTAURANT, frame)
    own = {(c.u, c.v, c.template) for c in compiled.constraints if c.implicit == "the seat faces the table"}
    assert own == {("s", "table", "position1"), ("s", "table", "orientation")}
    # a chair 24 degrees off facing the table, its sitter 10 degrees off the table and 14 off the chair: the
    # sitter's rules are met, the chair's own is not
    state = compiled.zero_state()
    index = {n: i for i, n in enumerate(compiled.instances)}
    for name, yaw in (("s", -math.pi / 2 + math.radians(24)), ("c", -math.pi / 2 + math.radians(10))):
        state[0, 0, index[name], [X, Y, YAW]] = 0.0, 0.85, yaw
    report = {(c.u, c.v, c.template): ok for c, _, ok in compiled.report(state[0])}
    assert report[("c", "table", "orientation")] and report[("c", "s", "orientation")]
    assert report[("s", "table", "position1")] and not report[("s", "table", "orientation")]


@pytest.mark.parametrize("name, chair, target", [("take-orders", "chair1", "table"),
                                                 ("barber-service", "barber_chair", "mirror"),
                                                 ("presentation", "chair1", "screen")])
def test_solved_seats_face_what_they_are_for(name, chair, target):
    problem = next(p for p in reference_problems() if p.name == name)
    compiled = compile_constraints(load_spec(problem.spec), read_snippet(problem.keyframes).keyframes)
    assert any(c.u == chair and c.v == target and c.implicit for c in compiled.constraints)
    result = instantiate(compiled, seed=0)
    own = [r for r in result.report if r.constraint.u == chair and r.constraint.kind == "orientation"]
    assert own and all(r.satisfied for r in own)


def test_a_head_with_nothing_to_look_at_looks_ahead():
    frames = [(TABLE + [("w", "waiter"), ("c", "customer")], [("w", "w", "walking"), ("c", "table", "on the side of")]),
              (TABLE + [("w", "waiter"), ("c", "customer")], [("w", "c", "look at"), ("c", "table", "on the side of")])]
    compiled, problem = solve_problem(RESTAURANT, *frames)
    assert "head" not in problem.variables[problem.var_of[0, problem.index["w"]]].params
    assert "head" in problem.variables[problem.var_of[1, problem.index["w"]]].params
    assert "head" not in problem.variables[problem.var_of[0, problem.index["c"]]].params
    result = instantiate(compiled, seed=0, iterations=300)
    assert result.snippet.poses[0]["w"].head == 0.0 and result.snippet.poses[0]["c"].head == 0.0
    state = problem.decode(problem.random_params(np.random.default_rng(0), 4, STAGE_3D))
    assert np.all(state[:, 0, problem.index["w"], HEAD] == 0.0)


# -- tolerances --------------------------------------------------------------------------------------------


def test_a_template_tolerance_is_what_met_means():
    text = open(RESTAURANT, encoding="utf-8").read()
    gaze = "        s: dot(u.head_forward, dir(u.head, v.position))\n        when: u is character\n"
    strict_text = text.replace(gaze, gaze + "        tolerance: 2\n")
    assert strict_text != text
    strict, default = parse_spec(strict_text, "strict.yaml"), load_spec(RESTAURANT)
    frame = KeyframeDescription.build([("w", "waiter"), ("m", "menu")], [("w", "m", "look at")])
    for spec, met in ((default, True), (strict, False)):  # the head 5 degrees off the menu
        compiled = compile_constraints(spec, [frame])
        state = compiled.zero_state()[0]
        state[0, compiled.instances.index("m"), [X, Y, YAW]] = 2.0, 0.0, math.pi
        state[0, compiled.instances.index("w"), HEAD] = math.radians(5)
        rows = {c.template: ok for c, _, ok in compiled.report(state) if c.u == "w"}
        assert rows["orientation1"] is met
        problem = Problem(compiled)
        assert problem.violations(problem.clip(np.zeros((1, problem.dim))), STAGE_3D).shape[1] >= 1
    position = next(t for t in strict.edges["talk to"].templates if t.kind == "position")
    assert position.cost_tolerance == 0.01 and position.met_within == pytest.approx(0.01005, abs=1e-5)
    metre = parse_spec(text.replace("      - kind: position\n        D: 1.5\n",
                                    "      - kind: position\n        D: 1.5\n        tolerance: 0.05\n"), "m.yaml")
    position = next(t for t in metre.edges["talk to"].templates if t.kind == "position")
    assert position.cost_tolerance == pytest.approx(1 - math.exp(-0.05))
    with pytest.raises(SpecError, match="takes no 'tolerance'"):
        parse_spec(text.replace("        anchor: hand\n", "        anchor: hand\n        tolerance: 1\n"), "a.yaml")


def test_via_names_an_interaction():
    text = open(RESTAURANT, encoding="utf-8").read()
    with pytest.raises(SpecError, match="unknown edge category 'sits on'"):
        parse_spec(text.replace("    via: sit on\n", "    via: sits on\n"), "via.yaml")


# -- the independent check ---------------------------------------------------------------------------------


@pytest.mark.parametrize("problem_ref", reference_problems(), ids=lambda p: p.name)
def test_solved_reference_keyframes_pass_the_independent_check(problem_ref):
    from app.check import check_snippet, format_verdict

    spec = load_spec(problem_ref.spec)
    compiled = compile_constraints(spec, read_snippet(problem_ref.keyframes).keyframes)
    result = instantiate(compiled, seed=0)
    verdict = check_snippet(result.snippet, spec, walks=False)
    assert verdict.passed, format_verdict(verdict)
