"""The snippet file format: versioned JSON, validated against ``schemas/snippet.schema.json`` on load.

One format serves keyframe description files (no ``poses``) and instantiated snippets (``poses``
per keyframe). A bad file raises :class:`~snippet.errors.DataError` naming the file and the JSON path.
Writes are atomic: the file appears complete or not at all.
"""

from __future__ import annotations

import json
import os
import tempfile
from functools import cache
from importlib import resources
from pathlib import Path

import jsonschema

from snippet.errors import DataError
from snippet.model import CharacterPose, Edge, KeyframeDescription, Node, ObjectPose, Snippet

FORMAT = "activity-snippets/snippet"
VERSION = 1


@cache
def _validator() -> jsonschema.Draft202012Validator:
    schema = json.loads(resources.files("snippet").joinpath("schemas/snippet.schema.json").read_text())
    return jsonschema.Draft202012Validator(schema)


def json_path(parts) -> str:
    """``$.keyframes[2].edges[0].target`` from a sequence of keys and indices.

    >>> json_path(["keyframes", 2, "edges", 0, "target"])
    '$.keyframes[2].edges[0].target'
    """
    text = "$"
    for part in parts:
        text += f"[{part}]" if isinstance(part, int) else f".{part}"
    return text


def check_format(data, name: str, fmt: str, version: int, error: type[DataError] = DataError) -> None:
    """A versioned file's ``format`` and ``version``, when given, must be ``fmt`` and ``version``."""
    if isinstance(data, dict) and data.get("format") not in (None, fmt):
        raise error(f"{name}: $.format: this is a {data.get('format')!r} file, not {fmt!r}")
    if isinstance(data, dict) and data.get("format") == fmt and data.get("version") not in (None, version):
        raise error(f"{name}: $.version: version {data.get('version')!r} is not supported (this is "
                    f"version {version})")


def schema_error(validator: jsonschema.Draft202012Validator, data) -> jsonschema.ValidationError | None:
    """The most specific of ``data``'s schema errors (the deepest path; inside a ``oneOf``, its deepest
    alternative's), or ``None`` for valid data."""
    errors = list(validator.iter_errors(data))
    if not errors:
        return None
    error = max(errors, key=lambda e: len(e.absolute_path))
    if error.validator == "oneOf" and error.context:
        error = max(error.context, key=lambda e: len(e.absolute_path))
    return error


def snippet_from_dict(data, name: str = "<snippet>") -> Snippet:
    """Validate plain data and build a :class:`Snippet`."""
    check_format(data, name, FORMAT, VERSION)
    error = schema_error(_validator(), data)
    if error is not None:
        raise DataError(f"{name}: {json_path(error.absolute_path)}: {error.message}")
    keyframes = [keyframe_from_dict(frame, k, name) for k, frame in enumerate(data["keyframes"])]
    poses = None
    if "poses" in data:
        if len(data["poses"]) != len(keyframes):
            raise DataError(f"{name}: $.poses: {len(data['poses'])} pose sets for {len(keyframes)} keyframes")
        poses = []
        for k, frame_poses in enumerate(data["poses"]):
            frame = keyframes[k]
            converted = {}
            for node_id, pose in frame_poses.items():
                if node_id not in frame:
                    raise DataError(f"{name}: {json_path(['poses', k, node_id])}: no node {node_id!r} in keyframe {k}")
                position = tuple(float(x) for x in pose["position"])
                converted[node_id] = (CharacterPose(position, float(pose["body"]), float(pose["head"]))
                                      if "body" in pose else ObjectPose(position, float(pose["orientation"])))
            poses.append(converted)
    return Snippet(data["label"], data["venue"], tuple(keyframes), None if poses is None else tuple(poses),
                   data.get("source"))


def keyframe_from_dict(frame: dict, k: int, name: str, error: type[DataError] = DataError) -> KeyframeDescription:
    """One schema-valid keyframe object (the k-th of file ``name``): ids unique, edges between its nodes."""
    ids: set[str] = set()
    nodes = []
    for i, n in enumerate(frame["nodes"]):
        if n["id"] in ids:
            raise error(f"{name}: {json_path(['keyframes', k, 'nodes', i, 'id'])}: node id {n['id']!r} "
                        "appears twice in this keyframe")
        ids.add(n["id"])
        nodes.append(Node(n["id"], n["category"], n.get("fixed", False)))
    edges = []
    for j, e in enumerate(frame.get("edges", [])):
        for end in ("source", "target"):
            if e[end] not in ids:
                raise error(f"{name}: {json_path(['keyframes', k, 'edges', j, end])}: no node "
                            f"{e[end]!r} in this keyframe")
        edges.append(Edge(e["source"], e["target"], frozenset(e["categories"]), e.get("fixed", False)))
    return KeyframeDescription(tuple(nodes), tuple(edges))


def snippet_to_dict(snippet: Snippet) -> dict:
    data = {"format": FORMAT, "version": VERSION, "label": snippet.label, "venue": snippet.venue}
    if snippet.source:
        data["source"] = snippet.source
    data["keyframes"] = [keyframe_to_dict(frame) for frame in snippet.keyframes]
    if snippet.poses is not None:
        data["poses"] = [{node_id: _pose_to_dict(p) for node_id, p in frame.items()} for frame in snippet.poses]
    return data


def keyframe_to_dict(frame: KeyframeDescription) -> dict:
    nodes = []
    for n in frame.nodes:
        entry = {"id": n.id, "category": n.category}
        if n.fixed:
            entry["fixed"] = True
        nodes.append(entry)
    edges = []
    for e in frame.edges:
        entry = {"source": e.source, "target": e.target, "categories": sorted(e.categories)}
        if e.fixed:
            entry["fixed"] = True
        edges.append(entry)
    return {"nodes": nodes, "edges": edges}


def _round(x: float) -> float:
    # fixed precision keeps files stable across platforms' last-bit differences
    value = round(float(x), 9)
    return 0.0 if value == 0 else value


def _pose_to_dict(pose) -> dict:
    position = [_round(x) for x in pose.position]
    if isinstance(pose, CharacterPose):
        return {"position": position, "body": _round(pose.body), "head": _round(pose.head)}
    return {"position": position, "orientation": _round(pose.orientation)}


def read_text(path: str | Path, error: type[DataError] = DataError, *, folder: str | None = None,
              binary: str | None = None) -> str:
    """A UTF-8 file's text; a missing, unreadable or undecodable file is one ``error`` naming it.

    ``folder`` and ``binary`` replace the generic "cannot read" message for a folder and for a file
    that is not UTF-8 text.
    """
    try:
        return Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except IsADirectoryError as problem:
        raise error(f"{path}: {folder or f'cannot read: {problem}'}") from None
    except UnicodeDecodeError as problem:
        raise error(f"{path}: {binary or f'cannot read: {problem}'}") from None
    except OSError as problem:
        raise error(f"{path}: cannot read: {problem}") from None


def read_json(path: str | Path, error: type[DataError] = DataError, **hints):
    """A JSON file's data (:func:`read_text`); invalid JSON is reported at its line and column."""
    text = read_text(path, error, **hints)
    try:
        return json.loads(text)
    except json.JSONDecodeError as problem:
        raise error(f"{path}:{problem.lineno}:{problem.colno}: not valid JSON: {problem.msg}") from None


def read_snippet(path: str | Path) -> Snippet:
    """Read and validate a snippet (or keyframe description) file."""
    return snippet_from_dict(read_json(path), str(path))


def dumps(data) -> str:
    return json.dumps(data, indent=2, ensure_ascii=False, allow_nan=False) + "\n"


def write_snippet(snippet: Snippet, path: str | Path) -> None:
    atomic_write_text(path, dumps(snippet_to_dict(snippet)))


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write a UTF-8 text file so that readers (and an interrupted run) see all of it or none of it."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write a file so that readers (and an interrupted run) see all of it or none of it."""
    path = Path(path)
    if path.is_dir():
        raise DataError(f"{path}: is a folder; give a file name to write")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as error:
        raise DataError(f"{path}: cannot write: {error.strerror or error}") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        # mkstemp makes the file private (0600): give it the mode an ordinary open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


