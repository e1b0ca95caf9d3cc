"""End to end: the shipped restaurant spec compiles the take-orders example through the CLI."""

import json

from app.cli import main


def test_compile_prints_table(capsys):
    assert main(["compile", "specs/restaurant.yaml"]) == 0
    out = capsys.readouterr().out
    assert "on the side of" in out and "dist(u.position, nearest(v.boundary, u.position))" in out


def test_compile_json_lists_instances(capsys):
    assert main(["compile", "specs/restaurant.yaml", "--json", "--keyframes", "examples/take-orders.json"]) == 0
    data = json.loads(capsys.readouterr().out)
    implicit = [i for i in data["instances"] if i["implicit"] == "just put down"]
    # customer1 puts menu1 down in keyframe 2, customer2 puts menu2 down in keyframe 3
    assert {(i["frame"], i["u"], i["v"]) for i in implicit} == {(2, "customer1", "menu1"), (3, "customer2", "menu2")}
    # and each occupied chair is at the side of the table, facing it, in every keyframe
    seats = {(i["frame"], i["u"], i["v"]) for i in data["instances"] if i["implicit"] == "the seat faces the table"}
    assert seats == {(k, chair, "table") for k in range(4) for chair in ("chair1", "chair2")}
