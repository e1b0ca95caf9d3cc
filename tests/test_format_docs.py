"""docs/keyframes.md, docs/datasets.md and docs/scenes.md: every example on the pages validates against the
shipped JSON Schema the page links and loads with the project's reader; the messages the pages quote are the
ones the readers give."""

from __future__ import annotations

import json
import re
from pathlib import Path

import jsonschema
import pytest
from test_own_venue import CLINIC

from app.scene import scene_from_dict
from constraints.compiler import check_descriptions, compile_constraints
from dsl.spec import load_spec, parse_spec
from generator.data.stats import spec_problem
from generator.dataset import read_dataset, schema_validator, sequence_from_dict
from snippet.errors import DataError
from snippet.io import read_snippet, snippet_from_dict

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
SCHEMAS = {"keyframes.md": "snippet/schemas/snippet.schema.json",
           "datasets.md": "generator/schemas/dataset.schema.json",
           "scenes.md": "snippet/schemas/scene.schema.json"}


def examples(page: str) -> list[dict]:
    """The ```json blocks of a page, decoded."""
    text = (DOCS / page).read_text(encoding="utf-8")
    return [json.loads(block) for block in re.findall(r"```json\n(.*?)```", text, re.S)]


def _validator(page: str) -> jsonschema.Draft202012Validator:
    if page == "datasets.md":
        return schema_validator()  # the line's schema with the snippet schema it refers to
    return jsonschema.Draft202012Validator(json.loads((ROOT / SCHEMAS[page]).read_text()))


@pytest.mark.parametrize("page", sorted(SCHEMAS))
def test_the_page_links_its_shipped_schema_and_the_readme_links_the_page(page):
    text = (DOCS / page).read_text(encoding="utf-8")
    assert f"(../{SCHEMAS[page]})" in text and (ROOT / SCHEMAS[page]).is_file()
    assert f"(docs/{page})" in (ROOT / "README.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("page", sorted(SCHEMAS))
def test_every_example_validates_against_the_schema(page):
    found = examples(page)
    assert found, f"{page} has no JSON example"
    validator = _validator(page)
    for example in found:
        assert list(validator.iter_errors(example)) == []


def test_the_keyframe_examples_load_and_the_first_compiles_in_the_restaurant(tmp_path):
    description, posed = examples("keyframes.md")
    for k, data in enumerate((description, posed)):
        path = tmp_path / f"example-{k}.json"
        path.write_text(json.dumps(data, indent=2))
        snippet = read_snippet(path)
        assert snippet.label == data["label"] and len(snippet.keyframes) == len(data["keyframes"])
    assert read_snippet(tmp_path / "example-0.json").poses is None
    assert read_snippet(tmp_path / "example-1.json").poses is not None
    restaurant = load_spec(ROOT / "specs" / "restaurant.yaml")
    keyframes = snippet_from_dict(description, "example").keyframes
    compiled = compile_constraints(restaurant, keyframes)
    check_descriptions(restaurant, keyframes)
    assert compiled.constraints  # the waiter's and the customer's edges become constraints


def test_the_dataset_example_is_one_line_of_a_dataset_in_its_venues_vocabulary(tmp_path):
    (line,) = examples("datasets.md")
    path = tmp_path / "data.jsonl"
    path.write_text(json.dumps(line) + "\n")
    (sequence,) = read_dataset(path)
    assert (sequence.id, sequence.split, sequence.snippet.venue) == ("check-in/0", "train", "clinic waiting room")
    clinic = parse_spec(CLINIC, "clinic.yaml")  # the user's own venue of tests/test_own_venue.py
    assert spec_problem(line, [clinic]) is None
    compile_constraints(clinic, sequence.snippet.keyframes)
    check_descriptions(clinic, sequence.snippet.keyframes)


def test_the_scene_example_is_read_against_the_restaurant():
    (data,) = examples("scenes.md")
    scene = scene_from_dict(data, load_spec(ROOT / "specs" / "restaurant.yaml"), "room.json")
    assert scene.ids == {"real-table", "real-chair-1", "real-chair-2", "me"}
    assert data == json.loads((ROOT / "examples" / "scenes" / "restaurant-corner.json").read_text())


def _quoted(page: str, start: str) -> str:
    """The message a page quotes in backticks, starting with ``start`` (line breaks inside it joined)."""
    text = (DOCS / page).read_text(encoding="utf-8")
    match = re.search(r"`(" + re.escape(start) + r"[^`]*)`", text)
    assert match, (page, start)
    return re.sub(r"\s*\n\s*", " ", match.group(1))


def test_the_quoted_messages_are_the_readers():
    description = examples("keyframes.md")[0]
    missing = {k: v for k, v in description.items() if k != "format"}
    with pytest.raises(DataError) as info:
        snippet_from_dict(missing, "take-orders.json")
    assert str(info.value) == _quoted("keyframes.md", "take-orders.json: $: 'format'")
    (line,) = examples("datasets.md")
    for change, start in ((lambda d: d.pop("format"), "data.jsonl:3: $: 'format'"),
                          (lambda d: d.update(split="training"), "data.jsonl:7: $.split")):
        bad = json.loads(json.dumps(line))
        change(bad)
        with pytest.raises(DataError) as info:
            sequence_from_dict(bad, f"data.jsonl:{start.split(':')[1]}")
        assert str(info.value) == _quoted("datasets.md", start)
    (scene,) = examples("scenes.md")
    scene["instances"][1].pop("position")
    with pytest.raises(DataError) as info:
        scene_from_dict(scene, load_spec(ROOT / "specs" / "restaurant.yaml"), "room.json")
    assert str(info.value) == _quoted("scenes.md", "room.json: $.instances[1] ('real-chair-1'):")
