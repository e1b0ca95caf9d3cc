"""`snippet data moma`: both MOMA release layouts, keyframes per interaction, the belong rule (section 5.4),
repeated structures dropped, one split per video, and files that are not MOMA (one message, exit 2, no output)."""

import copy
import json
from pathlib import Path

import pytest

from app.cli import main
from generator.data.moma import Box, Entity, Interaction, affiliations, convert, load_annotations, parse_annotations
from generator.dataset import read_dataset
from generator.errors import SourceError

DATA = Path(__file__).parent / "data"
OLDER = DATA / "moma-v1.json"  # transitive_actions / intransitive_actions as their own lists
NEWER = DATA / "moma-lrg.json"  # MOMA-LRG: actions folded into relationships / attributes, "[src] ... [trg]"


def edges(frame):
    return {(e.source, e.target, c) for e in frame.edges for c in e.categories}


def by_id(sequences):
    return {s.id: s for s in sequences}


# -- conversion --------------------------------------------------------------------------------------------


def test_both_release_layouts_give_the_same_sequences():
    older, newer = convert(load_annotations(OLDER)), convert(load_annotations(NEWER))
    assert older == newer
    assert [s.id for s in older] == ["moma/act-1/sact-1", "moma/act-1/sact-2", "moma/act-2/sact-4"]


def test_one_sequence_per_sub_activity_labelled_by_its_class():
    sequences = by_id(convert(load_annotations(OLDER)))
    assert {i: s.snippet.label for i, s in sequences.items()} == {
        "moma/act-1/sact-1": "ordering food", "moma/act-1/sact-2": "serving food", "moma/act-2/sact-4": "paying"}
    # the sub-activity without interactions ("leaving") has nothing to learn from
    assert not any(s.snippet.label == "leaving" for s in sequences.values())
    for s in sequences.values():
        assert s.snippet.venue == "moma" and s.snippet.source == "moma"


def test_interactions_become_keyframes_in_time_order():
    serve = by_id(convert(load_annotations(OLDER)))["moma/act-1/sact-2"].snippet
    # five interactions: h1 (10 s), h3 (12 s, listed before h2), h2 (11 s), h4 (13 s, same graph as h3),
    # h5 (14 s, nobody visible) -> three keyframes h1, h2, h3
    assert len(serve.keyframes) == 3
    first, second, third = serve.keyframes
    assert {(n.id, n.category) for n in first.nodes} == {("A", "waiter"), ("B", "customer"), ("C", "customer"),
                                                         ("1", "table"), ("2", "plate")}
    assert ("A", "2", "carrying") in edges(first) and ("B", "C", "talking to") in edges(first)
    assert first.statuses("A") == {"walking"} and first.statuses("B") == {"sitting"}
    assert ("A", "2", "touching") in edges(second) and second.statuses("A") == {"standing"}
    assert ("2", "1", "on the top of") in edges(third) and ("A", "1", "in front of") in edges(third)
    assert third.statuses("B") == {"sitting", "eating"}  # an attribute and an intransitive action
    assert "3" in third and third.node("3").category == "cup"


def test_lrg_placeholders_are_removed_from_class_names():
    raw = json.loads(NEWER.read_text())
    assert raw[0]["activity"]["sub_activities"][0]["higher_order_interactions"][0]["relationships"][0][
        "class_name"] == "[src] holding [trg]"
    order = by_id(convert(load_annotations(NEWER)))["moma/act-1/sact-1"].snippet
    assert ("B", "4", "holding") in edges(order.keyframes[0])


def test_an_unclaimed_item_belongs_to_the_person_whose_box_covers_it():
    serve = by_id(convert(load_annotations(OLDER)))["moma/act-1/sact-2"].snippet
    first, second, third = serve.keyframes
    # carried and touched by the waiter: the graph already says whose it is
    assert not any(c == "belong" for _, _, c in edges(first) | edges(second))
    # on the table in front of B: B's box covers the plate; the cup is 20 px right of C's box
    belong = {(s, t) for s, t, c in edges(third) if c == "belong"}
    assert belong == {("2", "B"), ("3", "C")}
    # the table is larger than every person: it belongs to nobody
    assert not any(s == "1" and c == "belong" for s, _, c in edges(third))
    order = by_id(convert(load_annotations(OLDER)))["moma/act-1/sact-1"].snippet
    assert ("4", "B", "belong") in edges(order.keyframes[1])  # the menu put down after ordering


def entity(entity_id, name, x, y, w, h):
    return Entity(entity_id, name, Box(x, y, w, h), entity_id.isalpha())


def test_belong_prefers_overlap_then_the_nearest_box_within_reach():
    a = entity("A", "customer", 0, 0, 110, 200)
    b = entity("B", "customer", 140, 90, 100, 400)
    # the item overlaps both; B covers more of it (20 x 20 px against 10 x 20), though A's centre is nearer
    item = entity("1", "phone", 100, 100, 60, 20)
    assert affiliations(Interaction(0, (a, b, item), (), ())) == [("1", "B")]
    # no overlap: the smaller gap wins (10 px from A, about 62 px from B)
    gap = entity("2", "phone", 120, 20, 5, 10)
    assert affiliations(Interaction(0, (a, b, gap), (), ())) == [("2", "A")]
    # out of reach: the gap (200 px) is more than half of A's 200 px height
    far = entity("3", "phone", 0, 400, 10, 10)
    assert affiliations(Interaction(0, (a, far), (), ())) == []
    # exactly at reach (a 100 px gap) it still belongs
    edge_of_reach = entity("4", "phone", 0, 300, 10, 10)
    assert affiliations(Interaction(0, (a, edge_of_reach), (), ())) == [("4", "A")]
    # an object related to any actor is not re-assigned; an object-object relation does not count
    assert affiliations(Interaction(0, (a, b, item), (("B", "looking at", "1"),), ())) == []
    shelf = entity("5", "shelf", 500, 500, 10, 10)
    assert affiliations(Interaction(0, (a, b, item, shelf), (("1", "on", "5"),), ())) == [("1", "B")]


def test_sequences_of_one_video_share_a_split():
    for seed in range(20):
        sequences = convert(load_annotations(OLDER), seed=seed)
        splits = {s.split for s in sequences if s.id.startswith("moma/act-1/")}
        assert len(splits) == 1
    # the split comes from the activity id: some seed sends the two videos to different splits
    assert any(len({s.split for s in convert(load_annotations(OLDER), seed=seed)}) == 2 for seed in range(50))


# -- the command -------------------------------------------------------------------------------------------


def test_cli_writes_a_dataset_that_reads_back(tmp_path, capsys):
    out = tmp_path / "moma.jsonl"
    assert main(["data", "moma", str(NEWER), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed == (f"wrote {out}: 3 sequences, 6 keyframes, 3 labels (3 train, 0 validation, 0 test); "
                       "1 sub-activity without interactions skipped\n")
    assert read_dataset(out) == convert(load_annotations(NEWER))
    again = tmp_path / "again.jsonl"
    assert main(["data", "moma", str(OLDER), "-o", str(again)]) == 0
    assert again.read_bytes() == out.read_bytes()  # same content, either layout, same bytes


# -- files that are not MOMA -------------------------------------------------------------------------------


def older() -> list:
    return json.loads(OLDER.read_text())


def first_hoi(data) -> dict:
    return data[0]["activity"]["sub_activities"][0]["higher_order_interactions"][0]


HOI = "$[0].activity.sub_activities[0].higher_order_interactions[0]"


def broken(change):
    data = copy.deepcopy(older())
    change(data)
    return data


CASES = [
    ({"format": "activity-snippets/snippet", "label": "x"}, "$: expected MOMA annotations: a list of videos, "
     "found an object with keys format, label"),
    ([1], "$[0]: expected a video {activity: ...} (an object), found 1 (a int)"),
    ([{"file_name": "a.mp4"}], "$[0]: missing key 'activity'"),
    (broken(lambda d: d[1]["activity"].pop("sub_activities")), "$[1].activity: missing key 'sub_activities'"),
    (broken(lambda d: first_hoi(d).pop("time")), f"{HOI}: missing key 'time'"),
    (broken(lambda d: first_hoi(d).update(time="soon")), f"{HOI}.time: expected the time in seconds, a number"),
    (broken(lambda d: first_hoi(d).pop("relationships")), f"{HOI}: missing key 'relationships'"),
    (broken(lambda d: first_hoi(d)["actors"][0].update(bbox=[1, 2, 3])),
     f"{HOI}.actors[0].bbox: expected [x, y, width, height] (four numbers), found [1, 2, 3]"),
    (broken(lambda d: first_hoi(d)["objects"][0].update(bbox=[1, 2, -3, 4])),
     f"{HOI}.objects[0].bbox: the width and height must not be negative"),
    (broken(lambda d: first_hoi(d)["actors"][0].update(id="7")),
     f"{HOI}.actors[0].id: an actor's id is '7'; MOMA writes actor ids as letters"),
    (broken(lambda d: first_hoi(d)["objects"][0].update(id=1)), f"{HOI}.objects[0].id: expected the id, a string"),
    (broken(lambda d: first_hoi(d)["objects"].append(dict(first_hoi(d)["objects"][0]))),
     f"{HOI}.objects[2].id: id '1' appears twice in this interaction (first at {HOI}.objects[0])"),
    (broken(lambda d: first_hoi(d)["transitive_actions"][0].update(target_id="9")),
     f"{HOI}.transitive_actions[0].target_id: no actor or object '9' in this interaction"),
    (broken(lambda d: first_hoi(d)["relationships"].append({"class_name": "near", "source_id": "B",
                                                             "target_id": "B"})),
     f"{HOI}.relationships[0].target_id: a relationship from 'B' to itself"),
    (broken(lambda d: first_hoi(d)["attributes"][0].pop("class_name")), f"{HOI}.attributes[0]: missing key "
     "'class_name'"),
    (broken(lambda d: d[0]["activity"]["sub_activities"][0]["higher_order_interactions"][1]["actors"][0].update(
        class_name="cook")), "$[0].activity.sub_activities[0].higher_order_interactions[1].actors[0].class_name: "
     f"'A' is a 'cook' here but a 'waiter' at {HOI}.actors[0]: ids are stable across a sub-activity"),
    (broken(lambda d: d[1]["activity"]["sub_activities"][0].update(id="sact-1")),
     "$[1].activity.sub_activities[0].id: sub-activity id 'sact-1' already appears at "
     "$[0].activity.sub_activities[0].id"),
]


@pytest.mark.parametrize("data, message", CASES)
def test_a_file_that_is_not_moma_is_named_with_its_json_path(data, message):
    with pytest.raises(SourceError) as caught:
        parse_annotations(data, "anns.json")
    assert str(caught.value).startswith(f"anns.json: {message}"), str(caught.value)


@pytest.mark.parametrize("text, message", [
    ("[{\"activity\": ", ":1:15: not valid JSON: Expecting value"),
    ("", ":1:1: not valid JSON"),
])
def test_bad_json_is_one_message_with_line_and_column(tmp_path, capsys, text, message):
    path = tmp_path / "anns.json"
    path.write_text(text)
    out = tmp_path / "out.jsonl"
    assert main(["data", "moma", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}{message}") and err.count("\n") == 1
    assert not out.exists()


def test_cli_bad_input_exits_2_without_output(tmp_path, capsys):
    bad = tmp_path / "anns.json"
    bad.write_text(json.dumps(broken(lambda d: first_hoi(d)["actors"][0].update(bbox="wide"))))
    out = tmp_path / "out.jsonl"
    assert main(["data", "moma", str(bad), "-o", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (f"error: {bad}: {HOI}.actors[0].bbox: expected the bounding box [x, y, width, height], "
                            "found the string 'wide'\n")
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]
    # a missing file, a folder, a binary file, and a file with no interaction at all
    for path, message in ((tmp_path / "missing.json", "no such file"), (tmp_path, "is a folder")):
        assert main(["data", "moma", str(path), "-o", str(out)]) == 2
        assert capsys.readouterr().err == f"error: {path}: {message}" + (
            "; give the annotation file (anns.json)\n" if path == tmp_path else "\n")
    binary = tmp_path / "anns.bin"
    binary.write_bytes(b"\x80\x81\xff")
    assert main(["data", "moma", str(binary), "-o", str(out)]) == 2
    assert "not a text file" in capsys.readouterr().err
    empty = tmp_path / "empty.json"
    empty.write_text("[]")
    assert main(["data", "moma", str(empty), "-o", str(out)]) == 2
    assert "no sub-activity has an annotated interaction" in capsys.readouterr().err
    assert not out.exists()


def test_a_failed_conversion_leaves_an_existing_output_untouched(tmp_path, capsys):
    out = tmp_path / "out.jsonl"
    out.write_text("previous\n")
    bad = tmp_path / "anns.json"
    bad.write_text("{}")
    assert main(["data", "moma", str(bad), "-o", str(out)]) == 2
    assert out.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["anns.json", "out.jsonl"]  # no temporary file left


def test_an_output_that_cannot_be_written_is_one_message(tmp_path, capsys):
    assert main(["data", "moma", str(OLDER), "-o", str(tmp_path)]) == 2
    assert capsys.readouterr().err == f"error: {tmp_path}: is a folder; give a file name to write\n"
    assert list(tmp_path.iterdir()) == []
