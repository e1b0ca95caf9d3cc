"""The dataset format (JSON Lines): round trips, validation errors with line numbers, splits, repeats, stats."""

import copy
import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.cli import main
from generator import dataset
from generator.data.stats import dataset_stats
from generator.dataset import (
    FORMAT,
    Sequence,
    drop_repeats,
    dumps_sequence,
    read_dataset,
    split_by_hash,
    split_of,
    write_dataset,
)
from generator.errors import DatasetError
from snippet.errors import DataError
from snippet.model import KeyframeDescription, Snippet


def frames():
    first = KeyframeDescription.build([("a", "chef", True), ("o", "onion"), ("p", "pot")],
                                      [("a", "o", "hold"), ("a", "p", "look at", True), ("a", "a", "walking")])
    second = KeyframeDescription.build([("a", "chef", True), ("o", "onion"), ("p", "pot")],
                                       [("o", "p", "inside"), ("a", "p", {"look at", "in contact with"})])
    third = KeyframeDescription.build([("a", "chef", True), ("p", "pot")], [("p", "p", "cooking")])
    return first, second, third


def sequences():
    first, second, third = frames()
    return [Sequence("t1/0", "train", Snippet("cook onion soup", "kitchen", (first, second, third), source="test")),
            Sequence("t1/1", "validation", Snippet("cook onion soup", "kitchen", (third,), source="test")),
            Sequence("t2/0", "test", Snippet("cook tomato soup", "kitchen", (second, third), source="other"))]


def write_lines(path, records):
    path.write_text("".join((r if isinstance(r, str) else json.dumps(r)) + "\n" for r in records))


def good_record():
    return json.loads(dumps_sequence(sequences()[0]))


# -- round trip ------------------------------------------------------------------------------------------


def test_round_trip_and_bytes(tmp_path):
    path = tmp_path / "sub" / "data.jsonl"
    assert write_dataset(path, sequences()) == 3
    back = read_dataset(path)
    assert back == sequences()
    assert back[0].snippet.keyframes[0].node("a").fixed
    assert back[0].snippet.keyframes[1].edge("a", "p").categories == {"look at", "in contact with"}
    text = path.read_text()
    lines = text.splitlines()
    assert len(lines) == 3 and text.endswith("\n")
    record = json.loads(lines[2])
    assert list(record) == ["format", "version", "label", "venue", "source", "split", "id", "keyframes"]
    assert record["format"] == FORMAT and record["split"] == "test" and record["source"] == "other"
    # deterministic: writing the read sequences gives the same bytes
    again = tmp_path / "again.jsonl"
    write_dataset(again, back)
    assert again.read_bytes() == path.read_bytes()
    assert not [p for p in path.parent.iterdir() if p.name.startswith(".")]  # no temporary file left


def test_sequence_checks():
    first, _, _ = frames()
    snippet = Snippet("x", "kitchen", (first,), source="test")
    with pytest.raises(ValueError, match="split 'dev'"):
        Sequence("a", "dev", snippet)
    with pytest.raises(ValueError, match="no source"):
        Sequence("a", "train", Snippet("x", "kitchen", (first,)))
    with pytest.raises(ValueError, match="no keyframes"):
        Sequence("a", "train", Snippet("x", "kitchen", (), source="test"))
    with pytest.raises(ValueError, match="appears twice"):
        write_dataset("/nonexistent/never-written.jsonl", [Sequence("a", "train", snippet)] * 2)


def test_blank_lines_are_skipped(tmp_path):
    path = tmp_path / "d.jsonl"
    write_lines(path, ["", good_record(), "   "])
    assert len(read_dataset(path)) == 1


# -- validation errors: FILE:LINE: $.path: message ---------------------------------------------------------


def bad(record_change):
    record = good_record()
    record_change(record)
    return record


@pytest.mark.parametrize("change, message", [
    (lambda r: r.update(split="dev"), r"\$\.split: 'dev' is not one of 'train', 'validation', 'test'"),
    (lambda r: r.pop("label"), r"\$: 'label' is required: it must be non-empty text"),
    (lambda r: r.update(extra=1), r"\$: unknown field 'extra'; the fields here are: 'format', 'version'"),
    (lambda r: r["keyframes"][1]["nodes"][0].update(category=""), r"\$\.keyframes\[1\]\.nodes\[0\]\.category"),
    (lambda r: r["keyframes"][0]["edges"][0].update(categories=[]), r"\$\.keyframes\[0\]\.edges\[0\]\.categories"),
    (lambda r: r["keyframes"][0]["edges"][0].update(target="ghost"),
     r"\$\.keyframes\[0\]\.edges\[0\]\.target: no node 'ghost' in this keyframe"),
    (lambda r: r["keyframes"][2]["nodes"].append({"id": "a", "category": "chef"}),
     r"\$\.keyframes\[2\]\.nodes\[2\]\.id: node id 'a' appears twice"),
    (lambda r: r.update(keyframes=[]), r"\$\.keyframes: \[\] should be non-empty"),
    (lambda r: r.update(version=2), r"\$\.version: version 2 is not supported"),
    (lambda r: r.update(format="activity-snippets/snippet"), r"\$\.format: this is an 'activity-snippets/snippet'"),
])
def test_validation_errors_name_line_and_path(tmp_path, change, message):
    path = tmp_path / "d.jsonl"
    write_lines(path, [good_record(), "", bad(change)])
    with pytest.raises(DatasetError, match=rf"^{path}:3: {message}"):
        read_dataset(path)


def test_bad_json_duplicate_id_and_missing_file(tmp_path):
    path = tmp_path / "d.jsonl"
    write_lines(path, [good_record(), '{"format": "activity-snippets/dataset",'])
    with pytest.raises(DatasetError, match=rf"^{path}:2:\d+: not valid JSON"):
        read_dataset(path)
    write_lines(path, [good_record(), good_record()])
    with pytest.raises(DatasetError, match=rf"^{path}:2: \$\.id: id 't1/0' already appears on line 1"):
        read_dataset(path)
    with pytest.raises(DataError, match="no such file"):
        read_dataset(tmp_path / "missing.jsonl")
    with pytest.raises(DataError, match="is a folder"):
        read_dataset(tmp_path)
    (tmp_path / "binary.jsonl").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(DataError, match="cannot read"):
        read_dataset(tmp_path / "binary.jsonl")


# -- splits and repeats ------------------------------------------------------------------------------------


def test_split_by_hash_is_deterministic_and_follows_fractions():
    keys = [f"k{i}" for i in range(3000)]
    splits = split_by_hash(keys, (0.6, 0.3, 0.1), seed=4)
    assert splits == split_by_hash(reversed(keys), (0.6, 0.3, 0.1), seed=4)  # order does not matter
    counts = {s: sum(v == s for v in splits.values()) for s in ("train", "validation", "test")}
    assert 1650 < counts["train"] < 1950 and 750 < counts["validation"] < 1050 and 200 < counts["test"] < 400
    assert split_by_hash(keys, (0.6, 0.3, 0.1), seed=5) != splits  # the seed matters
    assert set(split_by_hash(keys, (0.9, 0.1, 0.0)).values()) == {"train", "validation"}
    assert set(split_by_hash(keys, (1.0, 0.0, 0.0)).values()) == {"train"}
    with pytest.raises(ValueError, match="summing to 1"):
        split_of("k", (0.5, 0.5, 0.5))


def test_drop_repeats_keeps_first_of_each_run():
    first, second, third = frames()
    same_as_first = KeyframeDescription(tuple(reversed(first.nodes)), first.edges)  # node order is not structure
    kept = drop_repeats([first, same_as_first, second, third, third, first])
    assert kept == (first, second, third, first)
    assert drop_repeats([]) == ()


# -- the fast schema check agrees with the schema ------------------------------------------------------------

JSON_VALUES = st.recursive(st.none() | st.booleans() | st.integers(-2, 2) | st.sampled_from(["", "x", "train", 1.5]),
                           lambda inner: st.lists(inner, max_size=3) | st.dictionaries(
                               st.sampled_from(["id", "category", "nodes", "edges", "x"]), inner, max_size=3),
                           max_leaves=6)


def paths(value, prefix=()):
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from paths(item, (*prefix, key))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from paths(item, (*prefix, index))


@settings(max_examples=400, deadline=None)
@given(st.data())
def test_plain_check_never_passes_what_the_schema_rejects(data):
    record = good_record()
    path = data.draw(st.sampled_from(list(paths(record))[1:]))
    parent = record
    for part in path[:-1]:
        parent = parent[part]
    action = data.draw(st.sampled_from(["replace", "delete", "add", "duplicate"]))
    if action == "duplicate" and isinstance(parent, list):  # uniqueItems, duplicate ids
        parent.append(copy.deepcopy(parent[path[-1]]))
    elif action == "replace":
        parent[path[-1]] = data.draw(JSON_VALUES)
    elif action == "delete":
        del parent[path[-1]]
    elif isinstance(parent, dict):
        parent[data.draw(st.sampled_from(["extra", "fixed", "edges", "nodes"]))] = data.draw(JSON_VALUES)
    else:
        parent.append(data.draw(JSON_VALUES))
    if dataset.plainly_valid(record):
        assert dataset.schema_validator().is_valid(record), record


def test_plain_check_takes_good_records():
    assert dataset.plainly_valid(good_record())
    assert all(dataset.plainly_valid(json.loads(dumps_sequence(s))) for s in sequences())


# -- snippet data stats -------------------------------------------------------------------------------------


def test_stats_counts(tmp_path):
    stats = dataset_stats(sequences())
    assert stats["sequences"] == 3 and stats["keyframes"] == 6 and stats["transitions"] == 3
    assert stats["labels"] == {"cook onion soup": 2, "cook tomato soup": 1}
    assert stats["splits"] == {"train": 1, "validation": 1, "test": 1}
    assert stats["sources"] == {"test": 2, "other": 1}
    # node occurrences over the keyframes (first, second, third), (third), (second, third)
    assert stats["node_categories"] == {"chef": 6, "pot": 6, "onion": 3}
    # most frequent first, ties by name; a merged edge counts each of its categories
    assert list(stats["edge_categories"].items()) == [("look at", 3), ("in contact with", 2), ("inside", 2),
                                                      ("hold", 1)]
    assert stats["status_categories"] == {"cooking": 3, "walking": 1}
    assert stats["keyframes_per_sequence"] == {"min": 1, "median": 2, "max": 3, "mean": 2.0}
    # transitions: first -> second (2 edges deleted, 2 added), second -> third twice (the onion deleted with its
    # inside edge, the two chef -> pot categories deleted, cooking added)
    edits = stats["edits_per_transition"]
    assert edits["deleted_nodes"] == {"min": 0, "median": 1, "max": 1, "mean": 0.667}
    assert edits["deleted_edges"] == {"min": 2, "median": 2, "max": 2, "mean": 2.0}
    assert edits["added_edges"] == {"min": 1, "median": 1, "max": 2, "mean": 1.333}
    assert edits["total"] == {"min": 4, "median": 4, "max": 4, "mean": 4.0}


def test_stats_cli_tables_and_json(tmp_path, capsys):
    path = tmp_path / "d.jsonl"
    write_dataset(path, sequences())
    assert main(["data", "stats", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{path}: 3 sequences, 6 keyframes, 3 transitions")
    assert "cook tomato soup  1" in out and "deleted nodes" in out and "status" in out
    assert main(["data", "stats", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["file"] == str(path) and data == {"file": str(path), **dataset_stats(sequences())}


def test_stats_cli_bad_file(tmp_path, capsys):
    path = tmp_path / "d.jsonl"
    write_lines(path, [good_record(), bad(lambda r: r.update(split="dev"))])
    assert main(["data", "stats", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {path}:2: $.split:") and err.count("\n") == 1
