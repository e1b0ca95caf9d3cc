"""The snippet file format: round trips, validation messages naming the file and the JSON path, atomic writes."""

import json
import os
import re

import pytest

from snippet import io
from snippet.errors import DataError, UserError
from snippet.io import read_snippet, snippet_from_dict, snippet_to_dict, write_snippet
from snippet.model import CharacterPose, KeyframeDescription, ObjectPose, Snippet

EXAMPLE = "examples/take-orders.json"


def example_data() -> dict:
    with open(EXAMPLE, encoding="utf-8") as handle:
        return json.load(handle)


def two_frames() -> Snippet:
    first = KeyframeDescription.build([("w", "waiter", True), ("t", "table"), ("m", "menu")],
                                      [("w", "t", "on the side of"), ("w", "t", "look at", True),
                                       ("w", "w", "walking"), ("w", "m", "hold")])
    second = KeyframeDescription.build([("w", "waiter", True), ("t", "table"), ("m", "menu")],
                                       [("m", "t", "above"), ("w", "w", "standing")])
    return Snippet("serve food", "restaurant", (first, second), source="synthetic")


def with_poses(snippet: Snippet) -> Snippet:
    poses = tuple({"w": CharacterPose((0.5 * k, -1.25, 0.0), body=1.5, head=-0.25),
                   "t": ObjectPose((0.0, 0.0, 0.0), 0.0),
                   "m": ObjectPose((0.125, 0.25, 0.75 + k), -3.0)} for k in range(len(snippet.keyframes)))
    return Snippet(snippet.label, snippet.venue, snippet.keyframes, poses, snippet.source)


# -- round trips --------------------------------------------------------------------------------------------


def test_keyframes_round_trip(tmp_path):
    snippet = two_frames()
    path = tmp_path / "s.json"
    write_snippet(snippet, path)
    assert read_snippet(path) == snippet
    data = json.loads(path.read_text())
    assert data["format"] == io.FORMAT and data["version"] == io.VERSION
    assert "poses" not in data
    # merged categories are written as one sorted list; fixed only where set
    edge = next(e for e in data["keyframes"][0]["edges"] if (e["source"], e["target"]) == ("w", "t"))
    assert edge == {"source": "w", "target": "t", "categories": ["look at", "on the side of"], "fixed": True}
    assert data["keyframes"][0]["nodes"][0] == {"id": "w", "category": "waiter", "fixed": True}
    assert data["keyframes"][0]["nodes"][1] == {"id": "t", "category": "table"}


def test_poses_round_trip(tmp_path):
    snippet = with_poses(two_frames())
    path = tmp_path / "nested" / "dir" / "posed.json"  # folders are created
    write_snippet(snippet, path)
    back = read_snippet(path)
    assert back == snippet
    assert isinstance(back.poses[1]["w"], CharacterPose) and isinstance(back.poses[1]["m"], ObjectPose)
    assert back.poses[1]["w"].head == -0.25 and back.poses[1]["m"].position == (0.125, 0.25, 1.75)


def test_writing_is_deterministic(tmp_path):
    snippet = with_poses(two_frames())
    write_snippet(snippet, tmp_path / "a.json")
    write_snippet(read_snippet(tmp_path / "a.json"), tmp_path / "b.json")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()


def test_the_shipped_example_reads():
    snippet = read_snippet(EXAMPLE)
    assert snippet.label == "take orders" and snippet.venue == "restaurant"
    assert len(snippet.keyframes) == 4 and snippet.poses is None
    assert snippet.keyframes[0].edge("customer1", "menu1").categories == {"hold", "look at"}
    assert snippet_from_dict(snippet_to_dict(snippet)) == snippet


# -- validation: one message naming the file and the JSON path -----------------------------------------------


def error_for(mutate) -> str:
    data = example_data()
    mutate(data)
    with pytest.raises(DataError) as info:
        snippet_from_dict(data, "orders.json")
    return str(info.value)


def test_a_missing_field():
    message = error_for(lambda d: d.pop("label"))
    assert message == "orders.json: $: 'label' is required: it must be non-empty text"
    message = error_for(lambda d: d["keyframes"][2]["edges"][1].pop("target"))
    assert message.startswith("orders.json: $.keyframes[2].edges[1]: 'target' is required: it must be non-empty text")


def test_a_wrong_type():
    message = error_for(lambda d: d["keyframes"][1]["nodes"][2].update(id=3))
    assert message == "orders.json: $.keyframes[1].nodes[2].id: expected non-empty text, got the number 3"
    message = error_for(lambda d: d["keyframes"][0]["nodes"][0].update(fixed="yes"))
    assert message.startswith("orders.json: $.keyframes[0].nodes[0].fixed: expected true or false, got the text 'yes'")


def test_an_unknown_field():
    message = error_for(lambda d: d["keyframes"][0]["edges"][0].update(weight=1))
    assert message.startswith("orders.json: $.keyframes[0].edges[0]: ")
    assert "unknown field 'weight'; the fields here are: 'source', 'target'" in message


def test_an_edge_to_a_missing_node():
    message = error_for(lambda d: d["keyframes"][1]["edges"][2].update(target="ghost"))
    assert message == "orders.json: $.keyframes[1].edges[2].target: no node 'ghost' in this keyframe"
    message = error_for(lambda d: d["keyframes"][3]["edges"][0].update(source="nobody"))
    assert message == "orders.json: $.keyframes[3].edges[0].source: no node 'nobody' in this keyframe"


def test_a_duplicate_node_id():
    message = error_for(lambda d: d["keyframes"][1]["nodes"][2].update(id="table"))
    assert message == "orders.json: $.keyframes[1].nodes[2].id: node id 'table' appears twice in this keyframe"


def test_an_empty_category_list():
    message = error_for(lambda d: d["keyframes"][0]["edges"][0].update(categories=[]))
    assert message.startswith("orders.json: $.keyframes[0].edges[0].categories: ")


def test_a_wrong_format_or_version():
    assert error_for(lambda d: d.update(format="activity-snippets/spec")) == (
        "orders.json: $.format: must be 'activity-snippets/snippet' here, not 'activity-snippets/spec'")
    assert error_for(lambda d: d.update(version=7)) == (
        "orders.json: $.version: version 7 is not supported (this is version 1)")
    assert error_for(lambda d: d.pop("version")) == "orders.json: $: 'version' is required: it must be 1"


def test_bad_poses():
    frames = len(example_data()["keyframes"])
    message = error_for(lambda d: d.update(poses=[{}] * (frames - 1)))
    assert message == f"orders.json: $.poses: {frames - 1} pose sets for {frames} keyframes"
    message = error_for(lambda d: d.update(poses=[{"ghost": {"position": [0, 0, 0], "orientation": 0}}] * frames))
    assert message == "orders.json: $.poses[0].ghost: no node 'ghost' in keyframe 0"
    message = error_for(lambda d: d.update(poses=[{"table": {"position": [0, 0], "orientation": 0}}] * frames))
    assert message.startswith("orders.json: $.poses[0].table.position: ")
    message = error_for(lambda d: d.update(poses=[{"waiter": {"position": [0, 0, 0], "body": 0}}] * frames))
    assert message.startswith("orders.json: $.poses[0].waiter") and "'head'" in message


def test_not_an_object_at_all():
    with pytest.raises(DataError, match=r"^x\.json: \$: expected an object, got a list$"):
        snippet_from_dict([1, 2], "x.json")


def test_invalid_json_names_line_and_column(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{\n  "format": "activity-snippets/snippet",\n  "version": 1,\n  "label" "x"\n}\n')
    with pytest.raises(DataError) as info:
        read_snippet(path)
    assert re.fullmatch(rf"{re.escape(str(path))}:4:11: not valid JSON: Expecting ':' delimiter", str(info.value))


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(DataError, match="no such file"):
        read_snippet(tmp_path / "nothing.json")
    with pytest.raises(DataError, match="cannot read"):
        read_snippet(tmp_path)
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe\x00junk")
    with pytest.raises(DataError, match="cannot read"):
        read_snippet(binary)
    assert issubclass(DataError, UserError)


def test_a_bad_file_keeps_its_name_in_the_message(tmp_path):
    data = example_data()
    data["keyframes"][0]["nodes"][0]["category"] = ""
    path = tmp_path / "orders.json"
    path.write_text(json.dumps(data))
    with pytest.raises(DataError, match=rf"^{re.escape(str(path))}: \$\.keyframes\[0\]\.nodes\[0\]\.category: "):
        read_snippet(path)


# -- atomic writes ------------------------------------------------------------------------------------------


def test_a_failed_write_leaves_the_old_file_and_no_partial_one(tmp_path, monkeypatch):
    path = tmp_path / "s.json"
    write_snippet(two_frames(), path)
    before = path.read_bytes()

    def interrupted(src, dst):
        # the temporary file is complete at this point: an interruption must not leave it behind
        assert json.loads(open(src, encoding="utf-8").read())["poses"]
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(DataError, match="disk full"):  # one message, not a traceback
        write_snippet(with_poses(two_frames()), path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


def test_an_interrupted_write_of_a_new_file_leaves_nothing(tmp_path, monkeypatch):
    real_fdopen = os.fdopen

    class Failing:
        def __init__(self, handle):
            self.handle = handle

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.handle.close()

        def write(self, text):
            self.handle.write(text[: len(text) // 2])
            raise KeyboardInterrupt

    monkeypatch.setattr(os, "fdopen", lambda fd, *a, **k: Failing(real_fdopen(fd, *a, **k)))
    with pytest.raises(KeyboardInterrupt):
        write_snippet(two_frames(), tmp_path / "new.json")
    assert list(tmp_path.iterdir()) == []


def test_pose_values_are_written_with_fixed_precision(tmp_path):
    snippet = with_poses(two_frames())
    poses = ({**snippet.poses[0], "t": ObjectPose((1 / 3, -0.0, 1e-12), 2 / 3)},) + snippet.poses[1:]
    data = snippet_to_dict(Snippet(snippet.label, snippet.venue, snippet.keyframes, poses))
    assert data["poses"][0]["t"] == {"position": [0.333333333, 0.0, 0.0], "orientation": 0.666666667}
    assert json.loads(io.dumps(data)) == data


def test_written_files_get_the_ordinary_mode(tmp_path):
    import os
    import stat

    from snippet.io import atomic_write_text

    path = tmp_path / "x.json"
    atomic_write_text(path, "{}")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_writing_to_a_folder_or_an_unwritable_place_is_a_data_error(tmp_path):
    import pytest

    from snippet.errors import DataError
    from snippet.io import atomic_write_text

    with pytest.raises(DataError, match="is a folder"):
        atomic_write_text(tmp_path, "{}")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(DataError, match="cannot write"):
        atomic_write_text(blocker / "inside.json", "{}")
