"""A bound between keyframes: a placement template with ``between keyframes: true`` reads ``v`` as ``u`` in the
keyframe before (a waiter walks at most 0.8 m from one keyframe to the next)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from app.check import check_snippet
from constraints.compiler import compile_constraints
from constraints.reference import reference_costs
from constraints.testing import place, placement_costs
from dsl.errors import SpecError
from dsl.spec import parse_spec
from snippet.model import KeyframeDescription
from solver.pipeline import instantiate

RESTAURANT = Path("specs/restaurant.yaml").read_text(encoding="utf-8")
SHORT_WALKS = """
placement:
  - name: short walks
    when: u is waiter
    templates:
      - name: at most 0.8 m from where it was
        kind: position
        between keyframes: true
        D: 0.8
        d: dist(u.position, v.position)
"""


def short_walks(text: str = SHORT_WALKS):
    return parse_spec(RESTAURANT + text, "restaurant-short-walks.yaml")


def test_the_template_reads_v_as_u_in_the_keyframe_before():
    spec = short_walks()
    near = placement_costs(spec, place("waiter", 0.5, 0.0), before=place("waiter", 0.0, 0.0))
    far = placement_costs(spec, place("waiter", 2.0, 0.0), before=place("waiter", 0.0, 0.0))
    assert near["at most 0.8 m from where it was"] == 0.0
    assert far["at most 0.8 m from where it was"] == pytest.approx(1 - math.exp(-(2.0 - 0.8)))
    # one keyframe alone: nothing before it, so no such constraint
    assert "at most 0.8 m from where it was" not in placement_costs(spec, place("waiter", 2.0, 0.0))


def test_it_is_one_constraint_per_keyframe_after_the_first_where_the_waiter_was_there():
    spec = short_walks()
    frames = [KeyframeDescription.build([("t", "table"), ("w", "waiter")]),
              KeyframeDescription.build([("t", "table"), ("w", "waiter")]),
              KeyframeDescription.build([("t", "table")]),
              KeyframeDescription.build([("t", "table"), ("w", "waiter")])]
    compiled = compile_constraints(spec, frames)
    walks = [c for c in compiled.constraints if c.template == "at most 0.8 m from where it was"]
    assert [(c.frame, c.frame_of_v) for c in walks] == [(1, 0)]  # keyframe 4's waiter was not in keyframe 3
    # the vectorised closure and the one-at-a-time oracle agree on a random state
    state = np.random.default_rng(0).uniform(-2, 2, size=(1, len(frames), len(compiled.instances), 5))
    fast = [cost for c, cost, _ in compiled.report(state[0])]
    np.testing.assert_allclose(fast, reference_costs(compiled, state[0]), atol=1e-9)


def test_the_solver_keeps_the_walk_short_where_the_edges_would_send_it_far():
    """Keyframe 1: the waiter next to the table; keyframe 2: next to a chair that the table's other
    constraints put far off. With the bound, the waiter's two poses are at most 0.8 m apart (within the
    template's tolerance), and the snippet still passes the independent check."""
    nodes = [("t", "table"), ("c", "chair"), ("w", "waiter"), ("g", "customer")]
    frames = [KeyframeDescription.build(nodes, [("w", "t", "next to"), ("g", "c", "sit on"), ("g", "g", "sitting")]),
              KeyframeDescription.build(nodes, [("w", "c", "next to"), ("g", "c", "sit on"), ("g", "g", "sitting")])]
    free, bound = parse_spec(RESTAURANT, "restaurant.yaml"), short_walks()
    moved = {}
    for name, spec in (("free", free), ("bound", bound)):
        compiled = compile_constraints(spec, frames)
        result = instantiate(compiled, seed=1, iterations=1500, label="serve food")
        a, b = (np.array(result.snippet.poses[k]["w"].position[:2]) for k in (0, 1))
        moved[name] = float(np.hypot(*(b - a)))
        assert result.satisfied == result.total, [(r.constraint.template, r.cost) for r in result.unmet]
        assert check_snippet(result.snippet, spec).passed
    assert moved["bound"] <= 0.8 + 0.01 < moved["free"]


def test_misplaced_between_keyframes_is_one_message_at_its_place():
    text = RESTAURANT.replace("      - kind: position\n        D: 0.4\n",
                              "      - kind: position\n        between keyframes: true\n        D: 0.4\n", 1)
    assert text != RESTAURANT
    with pytest.raises(SpecError) as info:
        parse_spec(text, "bad.yaml")
    assert "'between keyframes' is for placement templates" in info.value.message
    assert info.value.line == text.splitlines().index("        between keyframes: true") + 1
    with pytest.raises(SpecError) as info:
        short_walks(SHORT_WALKS.replace("        between keyframes: true\n", ""))
    assert "a placement template is about u alone" in info.value.message and "between keyframes" in info.value.message


def test_compile_lists_what_v_is():
    from dsl.describe import describe_templates

    rows = [r for r in describe_templates(short_walks()) if r["edge"] == "placement: short walks"]
    assert rows[0]["conditions"] == "u is waiter; v is u in the keyframe before"
