"""The snippet file format: versioned JSON, validated against ``schemas/snippet.schema.json`` on load.

One format serves keyframe description files (no ``poses``) and instantiated snippets (``poses``
per keyframe). A bad file raises :class:`~snippet.errors.DataError` naming the file and the JSON path.
Writes are atomic: the file appears complete or not at all.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from pathlib import Path

import jsonschema

from snippet import guard
from snippet.errors import DataError
from snippet.model import CharacterPose, Edge, KeyframeDescription, Node, ObjectPose, Snippet

FORMAT = "activity-snippets/snippet"
VERSION = 1
# Bounded work (README, "Limits"): a file over these is refused as it is read, before any compiling or solving.
# 64 instances in each of 8 keyframes solve in 45 s and 250 MB; 1,000 in one keyframe never finished.
MAX_INSTANCES = 100  # instances in one keyframe
MAX_EDGES = 1000  # edges in one keyframe
MAX_KEYFRAMES = 200  # keyframes in one file
MAX_PLACEMENTS = 4000  # instances summed over a file's keyframes: what the solver places (10 tables x 40: 3,978)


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
        raise error(f"{name}: $.format: must be {fmt!r} here, not {data.get('format')!r}")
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


_JSON_TYPES = {"object": "an object", "array": "a list", "string": "text", "number": "a number",
               "integer": "a whole number", "boolean": "true or false", "null": "null"}


def _json_type(value) -> str:
    """What a decoded JSON value is, as messages say it: the value itself when it is short."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, int | float):
        return f"the number {value!r}"
    if isinstance(value, str):
        return f"the text {value!r}" if len(value) <= 40 else "a text"
    return {dict: "an object", list: "a list"}.get(type(value), type(value).__name__)


def _expected(schema: dict, root: dict) -> str:
    """What a schema asks for, in words: ``'activity-snippets/snippet'``, ``one of 'train', 'test'``, ``text``."""
    while "$ref" in schema and schema["$ref"].startswith("#/"):  # a local definition ($defs/id)
        for part in schema["$ref"][2:].split("/"):
            root_part = root.get(part, {}) if isinstance(root, dict) else {}
            root = root_part
        schema = root if isinstance(root, dict) else {}
    if "const" in schema:
        return repr(schema["const"])
    if "enum" in schema:
        return "one of " + ", ".join(repr(v) for v in schema["enum"])
    kind = schema.get("type")
    if isinstance(kind, str):
        what = _JSON_TYPES.get(kind, kind)
        if kind == "string" and schema.get("minLength"):
            what = "non-empty text"
        elif kind == "array" and schema.get("minItems"):
            least, most = schema["minItems"], schema.get("maxItems")
            what = f"a list of {least}" if least == most else f"a list of at least {least}"
            if _expected(schema.get("items", {}), root) in ("a number", "text"):
                what += " numbers" if _expected(schema["items"], root) == "a number" else " texts"
        return what
    return "given"


def schema_message(error: jsonschema.ValidationError, root: dict | None = None) -> str:
    """A schema error as one message that names what was expected (``root``: the whole schema, for its
    ``$defs``); jsonschema's own text where it says it already.

    >>> schema = {"type": "object", "required": ["format", "split"],
    ...           "properties": {"format": {"const": "activity-snippets/dataset"},
    ...                          "split": {"enum": ["train", "validation", "test"]}}}
    >>> validator = jsonschema.Draft202012Validator(schema)
    >>> schema_message(schema_error(validator, {"split": "train"}), schema)
    "'format' is required: it must be 'activity-snippets/dataset'"
    >>> schema_message(schema_error(validator, {"format": "activity-snippets/dataset", "split": "dev"}), schema)
    "'dev' is not one of 'train', 'validation', 'test'"
    """
    root = root if root is not None else error.schema
    schema = error.schema if isinstance(error.schema, dict) else {}
    if error.validator == "required":
        present = error.instance if isinstance(error.instance, dict) else {}
        missing = next((key for key in schema.get("required", ()) if key not in present), None)
        if missing is not None:
            expected = _expected(schema.get("properties", {}).get(missing, {}), root)
            return f"{missing!r} is required: it must be {expected}" if expected != "given" else \
                f"{missing!r} is required"
    if error.validator == "const":
        return f"{error.instance!r}: it must be {error.validator_value!r}"
    if error.validator == "enum":
        return f"{error.instance!r} is not one of {', '.join(repr(v) for v in error.validator_value)}"
    if error.validator == "type":
        return f"expected {_expected(schema, root)}, got {_json_type(error.instance)}"
    if error.validator == "additionalProperties" and isinstance(error.instance, dict):
        known = schema.get("properties", {})
        extra = sorted(key for key in error.instance if key not in known)
        if extra:
            return (f"unknown field {extra[0]!r}; the fields here are: "
                    + ", ".join(repr(key) for key in known))
    return error.message


def snippet_from_dict(data, name: str = "<snippet>") -> Snippet:
    """Validate plain data and build a :class:`Snippet`."""
    check_format(data, name, FORMAT, VERSION)
    error = schema_error(_validator(), data)
    if error is not None:
        raise DataError(f"{name}: {json_path(error.absolute_path)}: {schema_message(error, _validator().schema)}")
    if len(data["keyframes"]) > MAX_KEYFRAMES:
        raise DataError(f"{name}: $.keyframes: {len(data['keyframes'])} keyframes; a file holds at most "
                        f"{MAX_KEYFRAMES}")
    keyframes = [keyframe_from_dict(frame, k, name) for k, frame in enumerate(data["keyframes"])]
    placements = sum(len(frame.nodes) for frame in keyframes)
    if placements > MAX_PLACEMENTS:
        raise DataError(f"{name}: $.keyframes: {placements} instances over {len(keyframes)} keyframes; a file holds "
                        f"at most {MAX_PLACEMENTS} (summed over its keyframes)")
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
    if len(frame["nodes"]) > MAX_INSTANCES:
        raise error(f"{name}: {json_path(['keyframes', k, 'nodes'])}: {len(frame['nodes'])} instances; a keyframe "
                    f"holds at most {MAX_INSTANCES}")
    if len(frame.get("edges", [])) > MAX_EDGES:
        raise error(f"{name}: {json_path(['keyframes', k, 'edges'])}: {len(frame['edges'])} edges; a keyframe "
                    f"holds at most {MAX_EDGES}")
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


def edge_place(data, k: int, source: str, target: str, category: str) -> str | None:
    """``$.keyframes[k].edges[j] (source -> target, 'category')`` with ``j`` the place of that edge as written
    in ``data`` (a keyframe file's decoded JSON): the first entry from ``source`` to ``target`` that names
    ``category``, else the first between them; None when the file has none (an implied edge).

    >>> frame = {"nodes": [], "edges": [{"source": "w", "target": "w", "categories": ["standing"]},
    ...                                 {"source": "w", "target": "t", "categories": ["hold"]}]}
    >>> edge_place({"keyframes": [frame]}, 0, "w", "t", "hold")
    "$.keyframes[0].edges[1] (w -> t, 'hold')"
    """
    try:
        entries = list(data["keyframes"][k].get("edges", []))
    except (KeyError, IndexError, TypeError, AttributeError):
        return None
    between = [j for j, e in enumerate(entries) if isinstance(e, dict) and e.get("source") == source
               and e.get("target") == target]
    named = [j for j in between if category in (entries[j].get("categories") or ())]
    if not (named or between):
        return None
    return f"$.keyframes[{k}].edges[{(named or between)[0]}] ({source} -> {target}, {category!r})"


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
              binary: str | None = None, limit: int = guard.MAX_BYTES) -> str:
    """A regular UTF-8 file's text (:func:`snippet.guard.read_text`: no device, no FIFO, at most ``limit``
    bytes); a missing, unreadable or undecodable file is one ``error`` naming it.

    ``folder`` and ``binary`` replace the generic message for a folder and for a file that is not UTF-8 text.
    """
    return guard.read_text(path, error, limit=limit, folder=folder, binary=binary)


def read_json(path: str | Path, error: type[DataError] = DataError, **hints):
    """A JSON file's data (:func:`read_text`, :func:`snippet.guard.loads_json`); invalid JSON, nesting too deep,
    an integer too long or a NaN is reported at its line and column."""
    return guard.loads_json(read_text(path, error, **hints), str(path), error)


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
    """Write a file so that readers (and an interrupted run) see all of it or none of it
    (:func:`snippet.guard.write_file`: a device or a folder is never replaced, a full disk is one error)."""
    guard.write_file(path, data, DataError)
