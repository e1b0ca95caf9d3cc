"""Write ``restaurant-walk.json``: a small instantiated restaurant snippet for the animation and render tests.

Hand-placed, not solved, so the tests need no solver run: a waiter carries a plate from the west side
of the table to the east side (the straight line crosses the table; a chair with a seated customer
blocks the north), then puts the plate down on the table; a menu is on the table in keyframe 1 only.
Held and seated poses are computed from the spec's anchors, as the solver places them.

Run from the repository root::

    .venv/bin/python tests/data/make_restaurant_walk.py
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from constraints import geometry as geo
from dsl.spec import load_spec
from snippet.io import write_snippet
from snippet.model import CharacterPose, KeyframeDescription, ObjectPose, Snippet

ROOT = Path(__file__).resolve().parents[2]
OUT = Path(__file__).resolve().parent / "restaurant-walk.json"


def build() -> Snippet:
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    hand = spec.categories["waiter"].hand

    def held(x, y, body):
        point = geo.anchor_point(hand, np.array([x, y, 0.0, body, 0.0]))
        return ObjectPose(tuple(round(float(c), 9) for c in point), body)

    nodes = [("table", "table"), ("chair1", "chair"), ("customer1", "customer"), ("waiter", "waiter"),
             ("plate1", "plate")]
    seated = {"customer1": CharacterPose((0.0, 0.85, 0.0), -math.pi / 2, 0.3), "chair1": ObjectPose((0.0, 0.85, 0.0),
                                                                                                 -math.pi / 2)}
    frames = [
        KeyframeDescription.build(nodes, [
            ("customer1", "chair1", "sit on"), ("customer1", "customer1", "sitting"),
            ("waiter", "plate1", "hold"), ("waiter", "waiter", "walking")]),
        KeyframeDescription.build(nodes + [("menu1", "menu")], [
            ("customer1", "chair1", "sit on"), ("customer1", "customer1", "sitting"),
            ("waiter", "plate1", "hold"), ("waiter", "table", "on the side of"), ("menu1", "table", "above")]),
        KeyframeDescription.build(nodes, [
            ("customer1", "chair1", "sit on"), ("customer1", "customer1", "eating"),
            ("plate1", "table", "above"), ("waiter", "table", "on the side of"), ("waiter", "waiter", "standing")]),
    ]
    table = ObjectPose((0.0, 0.0, 0.0), 0.0)
    poses = [
        {"table": table, **seated, "waiter": CharacterPose((-1.4, 0.0, 0.0), 0.0, 0.0),
         "plate1": held(-1.4, 0.0, 0.0)},
        {"table": table, **seated, "customer1": CharacterPose((0.0, 0.85, 0.0), -math.pi / 2, 0.0),
         "waiter": CharacterPose((1.4, 0.0, 0.0), math.pi, 0.4), "plate1": held(1.4, 0.0, math.pi),
         "menu1": ObjectPose((0.1, -0.3, 0.75), 0.5)},
        {"table": table, **seated, "waiter": CharacterPose((0.75, -0.3, 0.0), math.pi, -0.2),
         "plate1": ObjectPose((0.25, -0.2, 0.75), 1.0)},
    ]
    return Snippet("serve food", "restaurant", tuple(frames), tuple(poses), "hand-placed test snippet")


if __name__ == "__main__":
    write_snippet(build(), OUT)
    print(f"wrote {OUT}")
