"""The shipped venue specs (specs/*.yaml) and the reference problems written against them (examples/*.json).

Every spec loads and prints its table; every example compiles against its venue's spec into a real set of
constraints; the specs between them cover the edge categories the paper relies on; the reception's side
rules and the barber's region rule reach the compiled expressions and change the costs as section 6.1.1
says; the example files are exactly what ``examples/make_examples.py`` writes.
"""

from __future__ import annotations

import importlib.util
import math
import re
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from constraints.compiler import CompiledConstraints, compile_constraints
from constraints.testing import cost, place
from dsl import ast
from dsl.spec import Spec, load_spec
from snippet.io import read_snippet
from snippet.state import YAW, X, Z

ROOT = Path(__file__).resolve().parent.parent
SPEC_FILES = sorted((ROOT / "specs").glob("*.yaml"))
EXAMPLE_FILES = sorted((ROOT / "examples").glob("*.json"))

# Issue 2, item 5: the edge categories the shipped specs must cover between them
INTERACTIONS = {"on the side of", "in contact with", "belong", "look at", "talk to", "sit on", "hold", "above",
                "next to"}
STATUSES = {"walking", "standing", "sitting", "cooking"}
# the paper's example activities (Fig. 1, 3, 8; section 7.2 for the kitchen)
LABELS = {"take orders", "serve food", "serve wine", "front desk reception", "barber service", "presentation",
          "cook onion soup"}


@cache
def spec_for(path: Path) -> Spec:
    return load_spec(path)


@cache
def specs_by_venue() -> dict[str, Spec]:
    return {spec_for(p).venue: spec_for(p) for p in SPEC_FILES}


@cache
def compiled_example(name: str) -> CompiledConstraints:
    snippet = read_snippet(ROOT / "examples" / name)
    return compile_constraints(specs_by_venue()[snippet.venue], snippet.keyframes)


def group_expressions(compiled: CompiledConstraints, edge: str, u: str, v: str) -> set[str]:
    """The compiled d or s (after the spec's rules) of every group of ``edge`` between two categories."""
    return {ast.unparse(g.expression) for g in compiled.groups
            if g.template.edge == edge and g.u_category.name == u and g.v_category.name == v}


def test_the_five_venues_are_shipped():
    assert {p.stem for p in SPEC_FILES} >= {"restaurant", "reception", "barber", "presentation", "kitchen"}
    assert len(specs_by_venue()) == len(SPEC_FILES), "two spec files declare the same venue"


@pytest.mark.parametrize("path", SPEC_FILES, ids=lambda p: p.stem)
def test_spec_loads_and_compile_prints_its_table(path, capsys):
    spec = spec_for(path)
    assert main(["compile", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"venue {spec.venue!r}")
    for edge in spec.edges:
        assert re.search(rf"^{re.escape(edge)}\s", out, re.MULTILINE), f"{edge!r} missing from the table"


@pytest.mark.parametrize("path", SPEC_FILES, ids=lambda p: p.stem)
def test_spec_imitates_the_restaurant(path):
    """Each venue keeps the restaurant's shape: a room held in place (a centre, or placement against its walls),
    characters, and the implicit rules."""
    spec = spec_for(path)
    assert spec.center is not None and spec.categories[spec.center].kind == "furniture" or spec.placement
    assert any(c.is_character for c in spec.categories.values())
    assert {r.name for r in spec.implicit} >= {"just put down", "about to pick up"}
    for edge in spec.edges.values():  # templates carry a name and sit under a category with a reverse
        assert edge.is_self or edge.reverse
    # the surfaces rule names furniture that really has top surfaces
    for rule in spec.surface_rules:
        assert all(spec.categories[name].tops for name in rule.on if name in spec.categories)


def test_specs_cover_the_required_edge_categories():
    interactions = set().union(*({n for n, e in s.edges.items() if not e.is_self} for s in specs_by_venue().values()))
    statuses = set().union(*({n for n, e in s.edges.items() if e.is_self} for s in specs_by_venue().values()))
    assert INTERACTIONS <= interactions, f"missing: {sorted(INTERACTIONS - interactions)}"
    assert STATUSES <= statuses, f"missing: {sorted(STATUSES - statuses)}"


def test_kitchen_has_the_overcooked_vocabulary():
    kitchen = specs_by_venue()["kitchen"]
    assert {"counter", "pot", "onion dispenser", "tomato dispenser", "dish dispenser", "serving window", "chef",
            "onion", "tomato", "dish", "soup"} <= set(kitchen.categories)
    assert {"on the side of", "in contact with", "belong", "look at", "talk to", "hold", "above", "next to",
            "inside"} <= {n for n, e in kitchen.edges.items() if not e.is_self}
    assert {"walking", "standing", "cooking", "ready", "chopping"} <= {n for n, e in kitchen.edges.items()
                                                                         if e.is_self}
    assert kitchen.categories["counter"].tops and kitchen.categories["pot"].tops


def test_reception_desk_has_front_back_and_two_surfaces():
    desk = specs_by_venue()["reception"].categories["desk"]
    assert {"front", "back"} <= set(desk.sides)
    assert set(desk.tops) == {"upper", "lower"}
    assert desk.tops["upper"].height > desk.tops["lower"].height
    # the upper surface is on the customer's (front, +x) side
    assert desk.tops["upper"].footprint.centroid()[0] > desk.tops["lower"].footprint.centroid()[0]


# -- the reference problems -----------------------------------------------------------------------------


@cache
def make_examples():
    """examples/make_examples.py, imported as a module (it is a script, not part of a package)."""
    spec = importlib.util.spec_from_file_location("make_examples", ROOT / "examples" / "make_examples.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the file runs
    spec.loader.exec_module(module)
    return module


def test_examples_are_what_the_generator_writes(tmp_path):
    module = make_examples()
    activities = module.build_all()
    assert {a.file for a in activities} == {p.name for p in EXAMPLE_FILES}
    for activity in activities:
        assert (ROOT / "examples" / activity.file).read_text(encoding="utf-8") == activity.text(), activity.file
    # the generator also writes them; twice gives the same bytes
    assert module.main(["--out", str(tmp_path)]) == 0
    first = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert module.main(["--out", str(tmp_path)]) == 0
    assert first == {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert module.main(["--check", "--out", str(tmp_path)]) == 0
    (tmp_path / "serve-food.json").write_text("{}", encoding="utf-8")
    assert module.main(["--check", "--out", str(tmp_path)]) == 1


def test_examples_are_the_papers_activities():
    labels = {read_snippet(p).label for p in EXAMPLE_FILES}
    assert labels == LABELS
    lengths = {read_snippet(p).label: len(read_snippet(p).keyframes) for p in EXAMPLE_FILES}
    assert lengths["take orders"] == 4 and lengths["serve food"] == 8
    assert all(4 <= n <= 8 for n in lengths.values())


@pytest.mark.parametrize("path", EXAMPLE_FILES, ids=lambda p: p.stem)
def test_example_compiles_against_its_venue(path, capsys):
    snippet = read_snippet(path)
    spec = specs_by_venue()[snippet.venue]
    compiled = compiled_example(path.name)
    constraints = compiled.constraints
    # non-trivial: several constraints in every keyframe, positions and orientations both
    per_frame = np.bincount([c.frame for c in constraints], minlength=compiled.n_frames)
    assert per_frame.min() >= 3, per_frame
    assert len(constraints) >= 30
    assert {c.kind for c in constraints} == {"position", "orientation"}
    assert compiled.attachments
    # the CLI lists the same instances
    assert main(["compile", spec.path, "--keyframes", str(path)]) == 0
    assert f"{len(constraints)} constraints" in capsys.readouterr().out


@pytest.mark.parametrize("path", EXAMPLE_FILES, ids=lambda p: p.stem)
def test_example_is_plausible(path):
    """Readable ids, a status on every character in every keyframe, items never floating unattached."""
    snippet = read_snippet(path)
    spec = specs_by_venue()[snippet.venue]
    for k, frame in enumerate(snippet.keyframes):
        for node in frame.nodes:
            assert re.fullmatch(r"[a-z]+(_[a-z]+)*\d*", node.id), node.id
            category = spec.categories[node.category]
            if category.is_character:
                assert frame.statuses(node.id), f"keyframe {k}: {node.id} has no status"
            if category.kind == "item":  # every item is held, put on something, worn or inside something
                attached = {a.child for a in compiled_example(path.name).attachments if a.frame == k}
                assert node.id in attached, f"keyframe {k}: {node.id} is attached to nothing"


def test_serve_food_serves_one_customer_after_the_other():
    frames = read_snippet(ROOT / "examples" / "serve-food.json").keyframes
    served = [[frame.has(f"plate{i}", "table", "above") for i in (1, 2)] for frame in frames]
    first = next(k for k, s in enumerate(served) if s[0])
    second = next(k for k, s in enumerate(served) if s[1])
    assert 0 < first < second
    assert all(frame.has("waitress", "waitress", "walking") for frame in (frames[0], frames[-1]))


# -- section 6.1.1: side rules (front desk reception) and region rules (barber service) ----------------


def test_reception_side_rules_bind_the_receptionist_to_the_back_and_the_others_to_the_front():
    compiled = compiled_example("front-desk-reception.json")
    for character, side in (("receptionist", "back"), ("customer", "front"), ("waiter", "front")):
        expressions = group_expressions(compiled, "on the side of", character, "desk")
        assert expressions, character
        assert all(f"side({side})" in e for e in expressions), (character, expressions)
        assert not any("boundary" in e for e in expressions)


def test_reception_side_rules_change_the_cost():
    """The receptionist belongs behind the desk, the customer in front of it (the desk faces +x)."""
    spec = "specs/reception.yaml"
    desk = place("desk", 0.0, 0.0)
    behind = dict(x=-0.6, facing=0.0)  # 0.2 m behind the back side, facing the desk
    in_front = dict(x=0.6, facing=math.pi)
    assert cost(spec, "on the side of", place("receptionist", **behind), desk) == 0.0
    assert cost(spec, "on the side of", place("receptionist", **in_front), desk) > 0.3
    assert cost(spec, "on the side of", place("customer", **in_front), desk) == 0.0
    assert cost(spec, "on the side of", place("customer", **behind), desk) > 0.3
    # round the desk's end: within 0.4 m of the front side's end point, but beside the desk, not in front
    round_the_end = place("customer", 0.2, 1.25, facing=math.pi)
    assert cost(spec, "on the side of", round_the_end, desk, template="across the desk") > 0.1
    assert cost(spec, "on the side of", place("customer", 0.6, 0.95, facing=math.pi), desk) == 0.0
    # across the desk they can still talk
    assert cost(spec, "talk to", place("customer", **in_front), place("receptionist", **behind)) == 0.0


def test_reception_bag_ends_on_the_upper_surface_by_the_customer():
    """Section 6.2.1: the bag belongs to the customer, so only the upper (front) surface satisfies it."""
    compiled = compiled_example("front-desk-reception.json")
    last = compiled.n_frames - 1
    frame = compiled.keyframes[last]
    assert frame.has("bag1", "desk", "above") and frame.has("bag1", "customer1", "belong")
    index = {node_id: i for i, node_id in enumerate(compiled.instances)}
    state = compiled.zero_state(batch=2)
    state[:, :, index["receptionist"], [X, YAW]] = -0.6, 0.0
    state[:, :, index["customer1"], [X, YAW]] = 0.6, math.pi
    upper, lower = (0.3, 1.1), (-0.2, 0.75)  # the two top surfaces' x and height
    for b, (x, z) in enumerate((upper, lower)):  # along the desk: the 0.35 m bag fits on the 0.3 m upper top
        state[b, :, index["bag1"], X], state[b, :, index["bag1"], Z] = x, z
        state[b, :, index["bag1"], YAW] = math.pi / 2
    bag_costs = np.zeros(2)
    for group in compiled.groups:
        mask = (group.frames == last) & (group.u_index == index["bag1"])
        bag_costs += group.costs(state)[:, mask].sum(axis=1)
    assert bag_costs[0] == 0.0 and bag_costs[1] > 0.1


def test_barber_contact_reaches_the_customers_head():
    compiled = compiled_example("barber-service.json")
    expressions = group_expressions(compiled, "in contact with", "barber", "customer")
    assert expressions and all("v.head" in e and "v.position" not in e for e in expressions)
    # the mirror is used from its front
    assert group_expressions(compiled, "next to", "customer", "mirror") == {
        "dist(u.position, nearest(v.side(front), u.position))"}
    # contact with items is unchanged
    spec = specs_by_venue()["barber shop"]
    reach = spec.edges["in contact with"].templates[0]
    barber, scissors = spec.categories["barber"], spec.categories["scissors"]
    assert ast.unparse(spec.bind(reach, barber, scissors)[0]) == "dist(u.position, v.boundary)"


def test_a_barber_works_beside_and_behind_the_barber_chair_not_in_front_of_it():
    """The barber chair's working side (its rear half and its back): a barber between the chair and the mirror,
    where the sitter's legs are, is not at its side; one beside the sitter's shoulder or behind the chair is."""
    chair = place("barber chair")  # facing +x, as the mirror it faces is in front of it
    in_front = cost("specs/barber.yaml", "on the side of", place("barber", 0.6, 0.0, facing=math.pi), chair)
    beside = cost("specs/barber.yaml", "on the side of", place("barber", -0.1, -0.5, facing=math.pi / 2), chair)
    behind = cost("specs/barber.yaml", "on the side of", place("barber", -0.55, 0.0, facing=0.0), chair)
    assert in_front > 0.1 and beside == 0.0 and behind == 0.0


def test_a_barber_at_the_chair_puts_the_comb_down_on_the_way():
    """As in the kitchen: after putting an item down (or before picking one up) a barber is near it, unless the
    keyframe has the barber at the barber chair already; and a customer is turned to the mirror by a heavier term
    on the chair than on each sitter (furniture has one pose for the whole snippet)."""
    from snippet.model import KeyframeDescription as Frame
    spec = specs_by_venue()["barber shop"]
    nodes = [("bob", "barber"), ("comb", "comb"), ("mirror", "mirror"), ("chair", "barber chair")]
    holding = Frame.build(nodes, [("bob", "comb", "hold")])
    for at_chair, contact in ((False, True), (True, False)):
        edges = [("comb", "mirror", "above")] + ([("bob", "chair", "on the side of")] if at_chair else [])
        compiled = compile_constraints(spec, [holding, Frame.build(nodes, edges)])
        assert any(c.implicit == "just put down" for c in compiled.constraints) == contact, at_chair
    weights = {t.name: t.weight for t in spec.edges["look at"].templates}
    assert weights["faces the seat"] > weights["faces back"]


def test_barber_region_rule_changes_the_cost():
    """The customer's head is 0.05 m ahead of the body: a barber 0.63 m in front reaches it (D = 0.6), 0.63 m
    behind does not; measured to the body, both would miss."""
    spec = "specs/barber.yaml"
    customer = place("customer", 0.0, 0.0, z=0.55, facing=0.0)
    assert cost(spec, "in contact with", place("barber", 0.63, 0.0, facing=math.pi), customer) == 0.0
    assert cost(spec, "in contact with", place("barber", -0.63, 0.0), customer) > 0.0
    # with no rule (barber to scissors): to the scissors' footprint (0.08 m from their centre along x)
    scissors = place("scissors", 0.0, 0.0, z=0.9)
    assert cost(spec, "in contact with", place("barber", -0.37, 0.0), scissors) == 0.0
    assert cost(spec, "in contact with", place("barber", -0.4, 0.0), scissors) > 0.0


def test_kitchen_soup_is_cooked_in_the_pot_and_served_in_a_dish():
    compiled = compiled_example("cook-onion-soup.json")
    links = {(a.frame, a.child, a.parent, a.edge) for a in compiled.attachments}
    onions = {a.child for a in compiled.attachments if a.parent == "pot1" and a.edge == "inside"}
    assert onions == {"onion1", "onion2", "onion3", "soup1"}
    last = compiled.n_frames - 1
    assert (last, "soup1", "dish1", "inside") in links and (last, "dish1", "serving_window", "above") in links
    frames = compiled.keyframes
    cooking = next(k for k, f in enumerate(frames) if f.has("pot1", "pot1", "cooking"))
    ready = next(k for k, f in enumerate(frames) if f.has("soup1", "soup1", "ready"))
    assert all(frames[cooking].has(f"onion{i}", "pot1", "inside") for i in (1, 2, 3)) and cooking < ready
    # both chefs take part
    assert {c.u for c in compiled.constraints if c.u.startswith("chef")} == {"chef1", "chef2"}


@pytest.mark.parametrize("path, talker, partner", [("specs/restaurant.yaml", "waiter", "customer"),
                                                   ("specs/barber.yaml", "barber", "customer"),
                                                   ("specs/reception.yaml", "customer", "receptionist"),
                                                   ("specs/reception.yaml", "receptionist", "customer")])
def test_talk_to_turns_a_standing_talkers_body_within_60_degrees(path, talker, partner):
    from constraints.testing import costs
    spec = load_spec(path)
    template = next(t for t in spec.edges["talk to"].templates if t.name == "body towards")
    assert template.met_within == 60.0 and template.cost_tolerance == pytest.approx(0.25)
    for turn in (0.0, 0.5, 1.0, math.pi / 3, 1.2, math.pi / 2, math.pi):  # the body this far off the partner
        got = costs(path, "talk to", place(talker, 0.0, 0.0, facing=turn), place(partner, 1.0, 0.0))["body towards"]
        assert got == pytest.approx((1 - math.cos(turn)) / 2, abs=1e-12)
        assert (got <= template.cost_tolerance + 1e-12) == (turn <= math.pi / 3 + 1e-9)


@pytest.mark.parametrize("path", ["specs/restaurant.yaml", "specs/barber.yaml"])
def test_a_seated_guests_body_keeps_to_its_seat_when_it_talks(path):
    from constraints.testing import costs
    got = costs(path, "talk to", place("customer", 0.0, 0.0, facing=math.pi / 2), place("customer", 1.0, 0.0))
    assert "body towards" not in got and got["head towards"] > 0.4  # only the head turns


def test_a_chef_watching_the_pot_while_talking_keeps_the_eyes_on_the_pot():
    """One head points one way: in the reference onion soup's fourth keyframe chef1 looks at the pot and talks
    to chef2 at the dish dispenser; only the look turns its head (the talk's other templates stay)."""
    compiled = compiled_example("cook-onion-soup.json")
    frame = compiled.keyframes[3]
    assert frame.has("chef1", "pot1", "look at") and frame.has("chef1", "chef2", "talk to")
    talk = {c.template for c in compiled.constraints if c.frame == 3 and (c.u, c.v) == ("chef1", "chef2")}
    assert talk == {"within earshot"}
    heads = {(c.u, c.v) for c in compiled.constraints if c.frame == 3 and c.template == "head towards"}
    assert heads == {("chef1", "pot1"), ("chef2", "chef1")}  # chef2 talks without looking elsewhere: it turns


def test_a_guests_bag_lies_on_the_reception_desks_upper_top_only():
    """A bag nobody holds goes on the counter's upper top, the guest's side; the receptionist's worktop behind it
    is for the forms, which may lie on either top."""
    spec = load_spec("specs/reception.yaml")
    bag, documents, desk = (spec.categories[name] for name in ("bag", "documents", "desk"))
    assert spec.tops_for(bag, desk) == ["upper"]
    assert spec.tops_for(documents, desk) == ["upper", "lower"]


def test_a_form_handed_across_the_reception_desk_asks_no_contact_with_the_others_hand():
    """The receptionist writes on a form and hands it to the guest: neither is asked to reach the form in the
    other's hand (0.8 m of desk between them); a form put on the desk is still one its writer stays near."""
    spec = load_spec("specs/reception.yaml")
    people = [("rita", "receptionist"), ("gus", "customer"), ("desk", "desk"), ("form", "documents")]
    from snippet.model import KeyframeDescription as Frame
    writing = Frame.build(people, [("rita", "form", "hold"), ("rita", "desk", "on the side of"),
                                   ("gus", "desk", "on the side of")])
    handed = Frame.build(people, [("gus", "form", "hold"), ("rita", "desk", "on the side of"),
                                  ("gus", "desk", "on the side of")])
    left = Frame.build(people, [("form", "desk", "above"), ("rita", "desk", "on the side of"),
                                ("gus", "desk", "on the side of")])
    implied = [{(c.frame, c.u, c.v, c.implicit) for c in compile_constraints(spec, frames).constraints if c.implicit}
               for frames in ([writing, handed], [writing, left], [left, handed])]
    assert implied[0] == set()
    assert implied[1] == {(1, "rita", "form", "just put down")}
    assert implied[2] == {(0, "gus", "form", "about to pick up")}  # picked up from the desk: near it before
