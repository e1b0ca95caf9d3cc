"""A top's headroom: how tall an item fits on a shelf under the next one, or in a box under its lid
(docs/spec-language.md, "Top surfaces"): the language and its errors, the descriptions that put a too-tall item
there (refused), the solver (a loose item is offered only the tops it fits under), and the independent check (an
item taller than its top's headroom collides with what is above it)."""

from __future__ import annotations

import json

import pytest

from app.check import check_snippet, format_verdict
from app.cli import main
from constraints.compiler import check_descriptions, compile_constraints
from constraints.errors import CompileError
from dsl.descriptions import attachments, violations
from dsl.errors import SpecError
from dsl.spec import parse_spec
from snippet.io import write_snippet
from snippet.model import KeyframeDescription as G
from snippet.model import ObjectPose, Snippet
from solver.pipeline import instantiate
from solver.problem import Problem

PANTRY = """format: activity-snippets/spec
version: 1
venue: pantry
room: {size: [4.0, 4.0], center: cabinet}
characters:
  footprint: {circle: 0.25}
  bands: [{name: body, from: 0.0, to: 1.7, footprint: {circle: 0.2}}]
  hands: [{height: 1.0, offset: [0.3, -0.15]}, {height: 1.0, offset: [0.3, 0.15]}]
nodes:
  cook: {kind: character}
  cabinet:
    kind: furniture
    footprint: {box: [0.4, 0.8]}
    bands: [{name: base, from: 0.0, to: 0.05}, {name: lid, from: 0.85, to: 0.9}]
    tops:
      top: {height: 0.9}
      shelf: {height: 0.45, footprint: {box: [0.36, 0.76]}, headroom: 0.4}
  cup: {kind: item, footprint: {circle: 0.04}, bands: [{from: 0.0, to: 0.1}]}
  bottle: {kind: item, footprint: {circle: 0.05}, bands: [{from: 0.0, to: 0.5}]}
  board: {kind: item, footprint: {box: [0.4, 0.5]}, bands: [{from: 0.0, to: 0.02}]}
edges:
  shelved:
    reverse: shelves
    when: u is item and v is cabinet
    templates:
      - {kind: attachment, parent: v, anchor: top, top: shelf, free: true}
  standing: {self: true}
rules:
  surfaces:
    - {when: u is item, on: [cabinet]}
"""


@pytest.fixture(scope="module")
def pantry():
    return parse_spec(PANTRY, "pantry.yaml")


def test_a_top_has_a_headroom(pantry):
    tops = pantry.categories["cabinet"].tops
    assert (tops["shelf"].headroom, tops["top"].headroom) == (0.4, None)
    for bad in ("0", "-0.2", "low"):
        text = PANTRY.replace("headroom: 0.4}", f"headroom: {bad}}}")
        with pytest.raises(SpecError) as info:
            parse_spec(text, "pantry.yaml")
        assert info.value.message.startswith("nodes.cabinet.tops.shelf.headroom: "), info.value.message
        index = text.index(f"headroom: {bad}") + len("headroom: ")
        assert (info.value.line, info.value.column) == (text.count("\n", 0, index) + 1,
                                                         index - text.rfind("\n", 0, index))


def test_a_bottle_put_on_a_shelf_too_low_for_it_is_refused(pantry):
    fits = G.build([("cabinet", "cabinet"), ("cup", "cup")], [("cup", "cabinet", "shelved")])
    too_tall = G.build([("cabinet", "cabinet"), ("bottle", "bottle")], [("bottle", "cabinet", "shelved")])
    check_descriptions(pantry, [fits])
    with pytest.raises(CompileError) as info:
        check_descriptions(pantry, [fits, too_tall])
    assert str(info.value) == ("$.keyframes[1]: keyframe 2: 'cabinet' (cabinet) has bottle (0.5 m tall) on its top "
                               "'shelf', which has 0.4 m of headroom")
    broken = violations(pantry, too_tall, attachments(pantry, [too_tall], 0), 0)
    assert [(v.node, v.top, v.partners, v.rule.name) for v in broken] == [("cabinet", "shelf", ("bottle",), "headroom")]


def test_compile_keyframes_reports_the_headroom(tmp_path, capsys):
    spec_path = tmp_path / "pantry.yaml"
    spec_path.write_text(PANTRY, encoding="utf-8")
    keyframes = tmp_path / "k.json"
    write_snippet(Snippet("stock", "pantry", (G.build([("cabinet", "cabinet"), ("bottle", "bottle")],
                                                      [("bottle", "cabinet", "shelved")]),)), keyframes)
    assert main(["compile", str(spec_path), "--keyframes", str(keyframes)]) == 2
    err = capsys.readouterr().err
    assert "has bottle (0.5 m tall) on its top 'shelf', which has 0.4 m of headroom" in err
    assert "Traceback" not in err
    assert main(["compile", str(spec_path), "--json"]) == 0
    rows = {row["category"]: row for row in json.loads(capsys.readouterr().out)["categories"]}
    assert rows["cabinet"]["headroom"] == {"shelf": 0.4} and "headroom" not in rows["cup"]


def test_a_loose_item_is_offered_only_the_tops_it_fits_under(pantry):
    frame = G.build([("cabinet", "cabinet"), ("cup", "cup"), ("bottle", "bottle")], [])
    problem = Problem(compile_constraints(pantry, [frame]))
    names = problem.compiled.instances
    shelf = problem._top_rows[(problem.index["cabinet"], "shelf")]
    top = problem._top_rows[(problem.index["cabinet"], "top")]
    offered = {names[v.instance]: sorted(row for _, row in v.candidates) for v in problem.variables
               if v.kind == "surface"}
    assert offered == {"cup": sorted([top, shelf]), "bottle": [top]}
    for seed in range(4):
        snippet = instantiate(problem.compiled, seed=seed).snippet
        assert snippet.poses[0]["bottle"].position[2] == pytest.approx(0.9)  # on the top, never on the shelf
        verdict = check_snippet(snippet, pantry)
        assert verdict.passed, format_verdict(verdict)


def test_a_loose_item_is_offered_only_the_tops_its_footprint_fits_on(pantry):
    """A 0.4 x 0.5 m board fits the cabinet's 0.4 x 0.8 m top, not its 0.36 m deep shelf at any turn: before,
    it was offered the shelf too and hung over its edge there."""
    frame = G.build([("cabinet", "cabinet"), ("board", "board"), ("cup", "cup")], [])
    problem = Problem(compile_constraints(pantry, [frame]))
    top = problem._top_rows[(problem.index["cabinet"], "top")]
    shelf = problem._top_rows[(problem.index["cabinet"], "shelf")]
    offered = {problem.compiled.instances[v.instance]: sorted(row for _, row in v.candidates)
               for v in problem.variables if v.kind == "surface"}
    assert offered == {"board": [top], "cup": sorted([top, shelf])}
    for seed in range(3):
        verdict = check_snippet(instantiate(problem.compiled, seed=seed).snippet, pantry)
        assert verdict.passed, format_verdict(verdict)


def test_a_shelf_s_only_place_keeps_its_item_and_the_check_reports_it(pantry):
    """Where no top has the headroom, the item keeps them all, and snippet check says it is too tall."""
    text = PANTRY.replace("top: {height: 0.9}", "top: {height: 0.9, headroom: 0.3}")
    spec = parse_spec(text, "pantry.yaml")
    frame = G.build([("cabinet", "cabinet"), ("bottle", "bottle")], [])
    problem = Problem(compile_constraints(spec, [frame]))
    [bottle] = [v for v in problem.variables if v.kind == "surface"]
    assert len(bottle.candidates) == 2
    verdict = check_snippet(instantiate(problem.compiled, seed=0).snippet, spec)
    assert [f.kind for f in verdict.failures] == ["collision"]


def test_the_check_reports_an_item_taller_than_its_shelf(pantry):
    frame = G.build([("cabinet", "cabinet"), ("cup", "cup"), ("bottle", "bottle")],
                    [("cup", "cabinet", "shelved")])
    poses = {"cabinet": ObjectPose((0.0, 0.0, 0.0), 0.0), "cup": ObjectPose((0.0, -0.2, 0.45), 0.0),
             "bottle": ObjectPose((0.0, 0.2, 0.45), 0.0)}  # loose, resting on the shelf
    verdict = check_snippet(Snippet("stock", "pantry", (frame,), (poses,)), pantry)
    assert [(f.kind, f.instances, round(f.depth, 3)) for f in verdict.failures] == [
        ("collision", ("bottle", "cabinet"), 0.1)]
    assert verdict.failures[0].detail == ("headroom: cabinet has bottle (0.5 m tall) on its top 'shelf', which has "
                                          "0.4 m of headroom: it reaches 0.100 m into what is above it")
    poses["bottle"] = ObjectPose((0.0, 0.2, 0.9), 0.0)  # on the top: no headroom there
    assert check_snippet(Snippet("stock", "pantry", (frame,), (poses,)), pantry).passed


# -- room on a top: what is linked onto it must fit on it ---------------------------------------------------


def crowded_shelf(n: int) -> G:
    return G.build([("cabinet", "cabinet")] + [(f"cup-{i:02}", "cup") for i in range(n)],
                   [(f"cup-{i:02}", "cabinet", "shelved") for i in range(n)])


def test_more_cups_than_a_shelf_s_area_holds_are_refused(pantry):
    # the shelf is 0.36 x 0.76 m (0.2736 m²), a cup 0.04 m round (0.00503 m²): 54 fit by area, 55 do not
    check_descriptions(pantry, [crowded_shelf(54)])
    with pytest.raises(CompileError) as info:
        check_descriptions(pantry, [crowded_shelf(55)])
    assert str(info.value) == (
        "$.keyframes[0]: keyframe 1: 'cabinet' (cabinet) has 55 items on its top 'shelf' (cup-00, cup-01, cup-02, "
        "cup-03, cup-04, cup-05, … 49 more) whose footprints cover 0.276 m², more than the top's 0.274 m²: they "
        "cannot lie on it without overlapping")
    shared = parse_spec(PANTRY.replace("headroom: 0.4}", "headroom: 0.4, shares: true}"), "pantry.yaml")
    check_descriptions(shared, [crowded_shelf(55)])  # a top that shares holds what overlaps


def test_instantiate_refuses_an_overfull_top_and_writes_nothing(tmp_path, capsys):
    spec_path, keyframes, out = tmp_path / "pantry.yaml", tmp_path / "k.json", tmp_path / "s.json"
    spec_path.write_text(PANTRY, encoding="utf-8")
    write_snippet(Snippet("stock", "pantry", (crowded_shelf(60),)), keyframes)
    assert main(["instantiate", str(keyframes), "--spec", str(spec_path), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "they cannot lie on it without overlapping" in err and "Traceback" not in err
    assert not out.exists()
