"""Training datasets: JSON Lines, one activity sequence per line (``schemas/dataset.schema.json``).

Each line is one object ``{"format": "activity-snippets/dataset", "version": 1, "label", "venue", "source",
"split", "id", "keyframes"}``; the keyframe objects are those of the snippet format
(``snippet/schemas/snippet.schema.json``, referenced, not copied). Files are read whole and validated line by
line: a bad line raises :class:`~generator.errors.DatasetError` as ``FILE:LINE: $.json.path: message``.
Writes are atomic and deterministic (same sequences, same bytes).

Examples
--------
>>> from snippet.model import KeyframeDescription, Snippet
>>> g = KeyframeDescription.build([("c", "chef"), ("p", "pot")], [("c", "p", "look at")])
>>> sequence = Sequence("trial-1/0", "train", Snippet("cook onion soup", "kitchen", (g,), source="synthetic"))
>>> import tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / "data.jsonl"
>>> write_dataset(path, [sequence])
1
>>> read_dataset(path) == [sequence]
True
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Callable, Iterable
from collections.abc import Sequence as SequenceOf
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

import jsonschema
from referencing import Registry, Resource

from generator.errors import DatasetError
from snippet import guard
from snippet.io import (
    atomic_write_text,
    json_path,
    keyframe_from_dict,
    keyframe_to_dict,
    read_text,
    schema_message,
)
from snippet.model import KeyframeDescription, Snippet

FORMAT = "activity-snippets/dataset"
VERSION = 1
SPLITS = ("train", "validation", "test")


@dataclass(frozen=True)
class Sequence:
    """One activity sequence of a dataset: an id unique in its file, a split, and the snippet (no poses).

    The snippet's ``source`` says where the sequence came from (``"overcooked-human"``, ``"moma"``,
    ``"synthetic"``) and must be set.
    """

    id: str
    split: str
    snippet: Snippet

    def __post_init__(self):
        if not self.id:
            raise ValueError("a sequence needs a non-empty id")
        if self.split not in SPLITS:
            raise ValueError(f"sequence {self.id!r}: split {self.split!r} is not one of {', '.join(SPLITS)}")
        if not self.snippet.source:
            raise ValueError(f"sequence {self.id!r}: the snippet has no source")
        if self.snippet.poses is not None:
            raise ValueError(f"sequence {self.id!r}: datasets hold keyframe descriptions only, not poses")
        if not self.snippet.keyframes:
            raise ValueError(f"sequence {self.id!r}: no keyframes")


@cache
def schema_validator() -> jsonschema.Draft202012Validator:
    """The JSON Schema of a dataset line (``schemas/dataset.schema.json``, with the snippet schema it refers to)."""
    snippet_schema = json.loads(resources.files("snippet").joinpath("schemas/snippet.schema.json").read_text())
    schema = json.loads(resources.files("generator").joinpath("schemas/dataset.schema.json").read_text())
    registry = Registry().with_resource(snippet_schema["$id"], Resource.from_contents(snippet_schema))
    return jsonschema.Draft202012Validator(schema, registry=registry)


def _schema_message(error: jsonschema.ValidationError) -> str:
    """A schema error that names the expected value (:func:`snippet.io.schema_message`); the local references
    (``#/$defs/id``) of the keyframes are the snippet schema's."""
    return schema_message(error, _snippet_schema())


@cache
def _snippet_schema() -> dict:
    return json.loads(resources.files("snippet").joinpath("schemas/snippet.schema.json").read_text())


def sequence_to_dict(sequence: Sequence) -> dict:
    snippet = sequence.snippet
    return {"format": FORMAT, "version": VERSION, "label": snippet.label, "venue": snippet.venue,
            "source": snippet.source, "split": sequence.split, "id": sequence.id,
            "keyframes": [keyframe_to_dict(frame) for frame in snippet.keyframes]}


def sequence_from_dict(data, where: str) -> Sequence:
    """Validate one decoded line; ``where`` (``FILE:LINE``) starts every error message."""
    if isinstance(data, dict) and data.get("format") != FORMAT and isinstance(data.get("format"), str):
        raise DatasetError(f"{where}: $.format: this is an {data['format']!r} record, not {FORMAT!r}")
    if isinstance(data, dict) and data.get("format") == FORMAT and data.get("version") != VERSION:
        raise DatasetError(f"{where}: $.version: version {data.get('version')!r} is not supported "
                           f"(this is version {VERSION})")
    if not plainly_valid(data):  # the schema's own message for whatever is wrong
        errors = list(schema_validator().iter_errors(data))
        if errors:
            error = max(errors, key=lambda e: len(e.absolute_path))
            raise DatasetError(f"{where}: {json_path(error.absolute_path)}: {_schema_message(error)}")
    keyframes = tuple(_keyframe(frame, k, where) for k, frame in enumerate(data["keyframes"]))
    return Sequence(data["id"], data["split"],
                    Snippet(data["label"], data["venue"], keyframes, source=data["source"]))


_TOP_KEYS = frozenset({"format", "version", "label", "venue", "source", "split", "id", "keyframes"})
_CONTROL = re.compile("[\x00-\x1f\x7f]")
_NODE_KEYS, _EDGE_KEYS = frozenset({"id", "category", "fixed"}), frozenset({"source", "target", "categories", "fixed"})


def _text(value) -> bool:
    return type(value) is str and value != ""


def _id(value) -> bool:  # the snippet schema's $defs/id
    return _text(value) and len(value) <= 200 and not _CONTROL.search(value)


def plainly_valid(data) -> bool:
    """The schema's conditions checked directly: jsonschema takes 10 ms a line, this a tenth of that.

    True only where the schema holds (tests/test_dataset.py checks the two agree on every invalid case); a line
    this rejects goes to jsonschema for the message.
    """
    if type(data) is not dict or data.keys() != _TOP_KEYS:
        return False
    if data["format"] != FORMAT or type(data["version"]) is not int or data["version"] != VERSION:
        return False
    if not all(_text(data[key]) for key in ("label", "venue", "source", "id")) or data["split"] not in SPLITS:
        return False
    frames = data["keyframes"]
    if type(frames) is not list or not frames:
        return False
    for frame in frames:
        if type(frame) is not dict or "nodes" not in frame or not frame.keys() <= {"nodes", "edges"}:
            return False
        nodes, edges = frame["nodes"], frame.get("edges", [])
        if type(nodes) is not list or type(edges) is not list:
            return False
        for node in nodes:
            if (type(node) is not dict or not node.keys() <= _NODE_KEYS or not _id(node.get("id"))
                    or not _text(node.get("category")) or type(node.get("fixed", False)) is not bool):
                return False
        for edge in edges:
            if (type(edge) is not dict or not edge.keys() <= _EDGE_KEYS or not _id(edge.get("source"))
                    or not _id(edge.get("target")) or type(edge.get("fixed", False)) is not bool):
                return False
            categories = edge.get("categories")
            if (type(categories) is not list or not categories or not all(_text(c) for c in categories)
                    or len(set(categories)) != len(categories)):
                return False
    return True


def _keyframe(frame: dict, k: int, where: str) -> KeyframeDescription:
    return keyframe_from_dict(frame, k, where, DatasetError)


def dumps_sequence(sequence: Sequence) -> str:
    """One line of a dataset file (no newline)."""
    return json.dumps(sequence_to_dict(sequence), ensure_ascii=False, allow_nan=False, separators=(",", ":"))


def write_dataset(path: str | Path, sequences: Iterable[Sequence]) -> int:
    """Write sequences, in the given order, as one JSON Lines file; atomic. Returns the number written.

    Ids must be unique in the file (``ValueError`` otherwise: that is a converter's bug, not a user's).
    """
    lines = []
    seen: set[str] = set()
    for sequence in sequences:
        if sequence.id in seen:
            raise ValueError(f"sequence id {sequence.id!r} appears twice")
        seen.add(sequence.id)
        lines.append(dumps_sequence(sequence) + "\n")
    atomic_write_text(path, "".join(lines))
    return len(lines)


def read_dataset(path: str | Path, check: Callable[[dict], str | None] | None = None) -> list[Sequence]:
    """Read and validate a dataset file. Blank lines are skipped; ids must be unique.

    ``check``: a further test of each line's data once it is valid (the categories of a venue spec, ``snippet
    data stats --spec``), which returns what is wrong with it, ``$.json.path: message`` with the file's own
    indices, or None; a problem is a :class:`DatasetError` at the line, as the schema's are.
    """
    path = Path(path)
    text = read_text(path, DatasetError, folder="is a folder, not a dataset file", limit=guard.MAX_DATA_BYTES)
    sequences = []
    first_line: dict[str, int] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{path}:{number}"
        data = guard.loads_json(line, str(path), DatasetError, first_line=number)
        sequence = sequence_from_dict(data, where)
        if sequence.id in first_line:
            raise DatasetError(f"{where}: $.id: id {sequence.id!r} already appears on line {first_line[sequence.id]}")
        first_line[sequence.id] = number
        problem = check(data) if check is not None else None
        if problem:
            raise DatasetError(f"{where}: {problem}")
        sequences.append(sequence)
    return sequences


def split_of(key: str, fractions: SequenceOf[float] = (0.8, 0.1, 0.1), seed: int = 0) -> str:
    """The split of one key, from a hash of ``seed`` and the key alone: stable as a dataset grows.

    ``fractions`` are the shares of train, validation and test (summing to 1; a share may be 0).

    >>> split_of("trial-17"), split_of("trial-17", seed=1) in SPLITS
    ('train', True)
    >>> split_of("anything", fractions=(0, 0, 1))
    'test'
    """
    if len(fractions) != len(SPLITS) or any(f < 0 for f in fractions) or abs(sum(fractions) - 1) > 1e-9:
        raise ValueError(f"fractions must be three non-negative shares summing to 1, got {tuple(fractions)}")
    digest = hashlib.sha256(f"{seed}\0{key}".encode()).digest()
    u = int.from_bytes(digest[:8], "big") / 2**64  # uniform in [0, 1)
    edge = 0.0
    for split, fraction in zip(SPLITS, fractions, strict=True):
        edge += fraction
        if u < edge and fraction > 0:
            return split
    return next(s for s, f in zip(reversed(SPLITS), reversed(fractions), strict=True) if f > 0)


def split_by_hash(keys: Iterable[str], fractions: SequenceOf[float] = (0.8, 0.1, 0.1),
                  seed: int = 0) -> dict[str, str]:
    """``{key: split}`` for sources without a split of their own (see :func:`split_of`).

    >>> splits = split_by_hash([f"video-{i}" for i in range(1000)])
    >>> sorted(set(splits.values()))
    ['test', 'train', 'validation']
    >>> 700 < sum(s == "train" for s in splits.values()) < 900
    True
    """
    return {key: split_of(key, fractions, seed) for key in keys}


def split_exactly(keys: Iterable[str], fractions: SequenceOf[float] = (0.8, 0.1, 0.1),
                  seed: int = 0) -> dict[str, str]:
    """``{key: split}`` with the shares met as closely as whole keys allow, for few keys (trials, videos).

    Keys are ranked by a seeded hash; the first ``round(n * validation)`` go to validation, the next
    ``round(n * test)`` to test, the rest to train. Deterministic for the same set of keys and seed.

    >>> splits = split_exactly([f"trial-{i}" for i in range(39)], (0.9, 0.1, 0.0))
    >>> sum(s == "validation" for s in splits.values()), sum(s == "train" for s in splits.values())
    (4, 35)
    """
    split_of("", fractions)  # checks the fractions
    keys = sorted(set(keys), key=lambda key: (hashlib.sha256(f"{seed}\0{key}".encode()).digest(), key))
    n_validation = round(len(keys) * fractions[1])
    n_test = min(round(len(keys) * fractions[2]), len(keys) - n_validation)
    out = {}
    for rank, key in enumerate(keys):
        out[key] = ("validation" if rank < n_validation else "test" if rank < n_validation + n_test else "train")
    return out


def drop_repeats(keyframes: Iterable[KeyframeDescription]) -> tuple[KeyframeDescription, ...]:
    """Drop each keyframe whose structure equals its predecessor's (section 5.4: redundant graphs).

    >>> a = KeyframeDescription.build([("c", "chef")], [("c", "c", "walking")])
    >>> b = KeyframeDescription.build([("c", "chef")], [("c", "c", "standing")])
    >>> [f.statuses("c") for f in drop_repeats([a, a, b, b, a])] == [{"walking"}, {"standing"}, {"walking"}]
    True
    """
    kept: list[KeyframeDescription] = []
    previous = None
    for frame in keyframes:
        structure = frame.structure()
        if structure != previous:
            kept.append(frame)
        previous = structure
    return tuple(kept)
