"""``snippet data moma ANNOTATIONS.json -o FILE``: MOMA / MOMA-LRG annotations as activity sequences.

The paper trains on MOMA (section 5.4). The published annotation file is a JSON list of videos; each has
an ``activity`` {``id``, ``class_name``, ``start_time``, ``end_time``, ``sub_activities``}; each
sub-activity {``id``, ``class_name``, ``start_time``, ``end_time``, ``higher_order_interactions``}; each
interaction {``id``, ``time``, ``actors``, ``objects``, ``relationships``, ``attributes`` and, in the
older release, ``transitive_actions`` and ``intransitive_actions``}. Actors and objects are
{``id``, ``class_name``, ``bbox`` [x, y, width, height]}; binary predicates (relationships, transitive
actions) are {``class_name``, ``source_id``, ``target_id``}; unary ones (attributes, intransitive actions)
{``class_name``, ``source_id``}. MOMA-LRG folds the actions into the relationships and attributes; both
layouts give the same keyframes. Keys the converter does not use (``file_name``, times of activities)
are neither required nor checked.

Conversion
----------
- One sequence per sub-activity, labelled by the sub-activity's ``class_name``; the sequences of one
  video share a split (``split_by_hash`` over activity ids), so no video leaks between train and test.
- Each interaction, in time order, is one keyframe. Nodes: its actors (characters) and objects, with the
  annotation's ids (actors letters, objects numbers, stable across a sub-activity) and class names as
  categories. Edges: relationships and transitive actions ``source -> target``; statuses (self edges):
  attributes and intransitive actions. Interactions with no entity are skipped.
- MOMA-LRG writes predicates with placeholders (``[src] talking to [trg]``); those are removed
  (``talking to``). Otherwise the class names are MOMA's own: they are *not* mapped onto the project's
  venue vocabularies (``specs/*.yaml``), and every record carries venue ``"moma"`` and source ``"moma"``.
  A model trained on them speaks MOMA's vocabulary.
- The affiliation edge ``belong`` (section 5.4: "which customer the plate is delivered to") is added from
  the bounding boxes, see :func:`affiliations`.
- Repeated structures are dropped (section 5.4, :func:`generator.dataset.drop_repeats`).

A file that does not follow the layout raises :class:`~generator.errors.SourceError` naming the file and
the JSON path of the first problem (``anns.json: $[3].activity.sub_activities[0]...: ...``); nothing is
written then.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from generator.dataset import Sequence, drop_repeats, split_by_hash
from generator.errors import SourceError
from snippet.guard import MAX_DATA_BYTES
from snippet.io import json_path, read_json
from snippet.model import Edge, KeyframeDescription, Node, Snippet

VENUE = "moma"
SOURCE = "moma"
BELONG = "belong"
# An unclaimed object's owner must be within this many of the owner's box heights (an arm's reach is
# about half a body's height; a box is as tall as the person in the image, standing or seated).
REACH = 0.5

_ACTOR_ID = re.compile(r"[A-Za-z]+")
_OBJECT_ID = re.compile(r"[0-9]+")
_PLACEHOLDER = re.compile(r"\[(src|trg)\]")


@dataclass(frozen=True)
class Box:
    """A bounding box in image pixels: top-left corner, width, height."""

    x: float
    y: float
    width: float
    height: float

    @property
    def area(self) -> float:
        return self.width * self.height

    @property
    def center(self) -> tuple[float, float]:
        return self.x + self.width / 2, self.y + self.height / 2

    def intersection(self, other: Box) -> float:
        w = min(self.x + self.width, other.x + other.width) - max(self.x, other.x)
        h = min(self.y + self.height, other.y + other.height) - max(self.y, other.y)
        return max(w, 0.0) * max(h, 0.0)

    def gap(self, other: Box) -> float:
        """The shortest distance between the two rectangles (0 when they touch or overlap)."""
        dx = max(other.x - (self.x + self.width), self.x - (other.x + other.width), 0.0)
        dy = max(other.y - (self.y + self.height), self.y - (other.y + other.height), 0.0)
        return math.hypot(dx, dy)


@dataclass(frozen=True)
class Entity:
    id: str
    class_name: str
    box: Box
    actor: bool


@dataclass(frozen=True)
class Interaction:
    """One higher-order interaction: its entities and predicates (class names cleaned)."""

    time: float
    entities: tuple[Entity, ...]
    binary: tuple[tuple[str, str, str], ...]  # (source, class, target)
    unary: tuple[tuple[str, str], ...]  # (source, class)


def affiliations(interaction: Interaction) -> list[tuple[str, str]]:
    """``(object, actor)`` pairs for the ``belong`` edges of one interaction (section 5.4).

    An object gets an owner only when the graph does not already tie it to an actor: it has no
    relationship or action with any actor of the interaction, in either direction (a plate "on" a table
    is unclaimed; a plate a waiter holds is not). Its owner is then chosen by the boxes:

    1. candidates are the actors whose box is larger than the object's (a portable item belongs to a
       person; a table larger than the people at it belongs to nobody);
    2. the candidate whose box covers the largest fraction of the object's box wins; when none overlaps
       it, the one with the smallest gap between the boxes; ties go to the nearer box centre, then the
       smaller id;
    3. the winner must be within reach: the gap is at most ``REACH`` times the actor box's height.

    Examples
    --------
    >>> def entity(id, name, x, y, w, h):
    ...     return Entity(id, name, Box(x, y, w, h), id.isalpha())
    >>> scene = Interaction(0.0, (entity("A", "customer", 0, 0, 100, 200), entity("B", "customer", 300, 0, 100, 200),
    ...                           entity("1", "plate", 90, 150, 30, 20), entity("2", "table", 0, 150, 400, 100),
    ...                           entity("3", "cup", 410, 100, 20, 20), entity("4", "menu", 50, 50, 20, 20)),
    ...                     binary=(("1", "on the top of", "2"), ("A", "holding", "4")), unary=())
    >>> affiliations(scene)  # the plate overlaps A most; the cup is 10 px from B; the menu is held
    [('1', 'A'), ('3', 'B')]
    """
    actors = [e for e in interaction.entities if e.actor]
    claimed = set()
    actor_ids = {a.id for a in actors}
    for source, _, target in interaction.binary:
        if source in actor_ids:
            claimed.add(target)
        if target in actor_ids:
            claimed.add(source)
    pairs = []
    for thing in interaction.entities:
        if thing.actor or thing.id in claimed:
            continue
        candidates = [a for a in actors if a.box.area > thing.box.area]
        if not candidates:
            continue
        ox, oy = thing.box.center

        def rank(actor: Entity, thing=thing, ox=ox, oy=oy):
            overlap = thing.box.intersection(actor.box) / thing.box.area if thing.box.area > 0 else 0.0
            ax, ay = actor.box.center
            return -overlap, thing.box.gap(actor.box), math.hypot(ax - ox, ay - oy), actor.id

        owner = min(candidates, key=rank)
        if thing.box.gap(owner.box) <= REACH * owner.box.height:
            pairs.append((thing.id, owner.id))
    return pairs


def keyframe(interaction: Interaction) -> KeyframeDescription:
    """The keyframe description of one interaction, with its ``belong`` edges."""
    nodes = tuple(Node(e.id, e.class_name) for e in interaction.entities)
    edges = [Edge(s, t, frozenset({c})) for s, c, t in interaction.binary]
    edges += [Edge(s, s, frozenset({c})) for s, c in interaction.unary]
    edges += [Edge(o, a, frozenset({BELONG})) for o, a in affiliations(interaction)]
    return KeyframeDescription(nodes, tuple(edges))


# -- reading and checking the annotation file -----------------------------------------------------------


def clean_class_name(name: str) -> str:
    """A MOMA class name without MOMA-LRG's ``[src]`` / ``[trg]`` placeholders.

    >>> clean_class_name("[src] talking to [trg]"), clean_class_name("on the top of")
    ('talking to', 'on the top of')
    """
    return " ".join(_PLACEHOLDER.sub(" ", name).split())


class _Checker:
    """Walks the decoded file; each ``expect_*`` raises one :class:`SourceError` with the JSON path."""

    def __init__(self, name: str):
        self.name = name

    def fail(self, path: list, message: str):
        raise SourceError(f"{self.name}: {json_path(path)}: {message}")

    def field(self, obj: dict, key: str, path: list, kind: type | tuple, what: str):
        if key not in obj:
            self.fail(path, f"missing key {key!r} ({what})")
        value = obj[key]
        if kind in (int, float, (int, float)):
            ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
        else:
            ok = isinstance(value, kind)
        if not ok:
            self.fail([*path, key], f"expected {what}, found {_describe(value)}")
        return value

    def text(self, obj: dict, key: str, path: list, what: str) -> str:
        value = self.field(obj, key, path, str, what)
        if not value.strip():
            self.fail([*path, key], f"expected {what}, found an empty string")
        return value

    def record(self, value, path: list, what: str) -> dict:
        if not isinstance(value, dict):
            self.fail(path, f"expected {what} (an object), found {_describe(value)}")
        return value

    def items(self, obj: dict, key: str, path: list, what: str, required: bool = True) -> list:
        if key not in obj and not required:
            return []
        return self.field(obj, key, path, list, f"a list of {what}")


def _describe(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return f"{str(value).lower()} (a boolean)"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return f"the string {shown!r}"
    return f"{value!r} (a {type(value).__name__})"


def _entity(check: _Checker, raw, path: list, actor: bool) -> Entity:
    what = "an actor" if actor else "an object"
    raw = check.record(raw, path, what)
    entity_id = check.field(raw, "id", path, str, "the id, a string")
    pattern, kind = (_ACTOR_ID, "letters") if actor else (_OBJECT_ID, "digits")
    if not pattern.fullmatch(entity_id):
        check.fail([*path, "id"], f"{what}'s id is {entity_id!r}; MOMA writes "
                   f"{'actor' if actor else 'object'} ids as {kind}")
    class_name = check.text(raw, "class_name", path, "the class name, a string")
    bbox = check.field(raw, "bbox", path, list, "the bounding box [x, y, width, height]")
    if len(bbox) != 4 or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                                 for v in bbox):
        check.fail([*path, "bbox"], f"expected [x, y, width, height] (four numbers), found {json.dumps(bbox)}")
    if bbox[2] < 0 or bbox[3] < 0:
        check.fail([*path, "bbox"], f"the width and height must not be negative, found {json.dumps(bbox)}")
    return Entity(entity_id, clean_class_name(class_name), Box(*map(float, bbox)), actor)


def _interaction(check: _Checker, raw, path: list, known: dict[str, tuple[str, bool, list]]) -> Interaction:
    """One interaction; ``known`` maps the sub-activity's ids to their class, kind and first place."""
    raw = check.record(raw, path, "a higher-order interaction")
    time = check.field(raw, "time", path, (int, float), "the time in seconds, a number")
    entities: list[Entity] = []
    ids: dict[str, list] = {}
    for key, actor in (("actors", True), ("objects", False)):
        for i, item in enumerate(check.items(raw, key, path, key)):
            where = [*path, key, i]
            entity = _entity(check, item, where, actor)
            if entity.id in ids:
                check.fail([*where, "id"], f"id {entity.id!r} appears twice in this interaction (first at "
                           f"{json_path(ids[entity.id])})")
            first = known.get(entity.id)
            if first is not None and first[0] != entity.class_name:
                check.fail([*where, "class_name"], f"{entity.id!r} is a {entity.class_name!r} here but a "
                           f"{first[0]!r} at {json_path(first[2])}: ids are stable across a sub-activity")
            known.setdefault(entity.id, (entity.class_name, actor, where))
            ids[entity.id] = where
            entities.append(entity)

    def end(item: dict, key: str, where: list) -> str:
        value = check.field(item, key, where, str, "an entity id, a string")
        if value not in ids:
            check.fail([*where, key], f"no actor or object {value!r} in this interaction")
        return value

    binary: list[tuple[str, str, str]] = []
    for key in ("relationships", "transitive_actions"):
        for i, item in enumerate(check.items(raw, key, path, "predicates", required=key == "relationships")):
            where = [*path, key, i]
            item = check.record(item, where, "a predicate {class_name, source_id, target_id}")
            name = clean_class_name(check.text(item, "class_name", where, "the class name, a string"))
            source, target = end(item, "source_id", where), end(item, "target_id", where)
            if source == target:
                check.fail([*where, "target_id"], f"a {key[:-1].replace('_', ' ')} from {source!r} to itself; "
                           "unary predicates go in attributes or intransitive_actions")
            binary.append((source, name, target))
    unary: list[tuple[str, str]] = []
    for key in ("attributes", "intransitive_actions"):
        for i, item in enumerate(check.items(raw, key, path, "predicates", required=key == "attributes")):
            where = [*path, key, i]
            item = check.record(item, where, "a predicate {class_name, source_id}")
            name = clean_class_name(check.text(item, "class_name", where, "the class name, a string"))
            unary.append((end(item, "source_id", where), name))
    return Interaction(float(time), tuple(entities), tuple(binary), tuple(unary))


@dataclass(frozen=True)
class SubActivity:
    activity_id: str
    id: str
    class_name: str
    interactions: tuple[Interaction, ...]


def parse_annotations(data, name: str = "<annotations>") -> list[SubActivity]:
    """Check decoded MOMA annotations and return their sub-activities, in file order.

    Raises :class:`SourceError` at the first place that does not follow the layout.
    """
    check = _Checker(name)
    if not isinstance(data, list):
        hint = ""
        if isinstance(data, dict):
            keys = ", ".join(sorted(map(str, data))[:6])
            hint = f" with keys {keys}" if keys else ""
        check.fail([], f"expected MOMA annotations: a list of videos, found {_describe(data)}{hint}")
    out: list[SubActivity] = []
    seen: dict[str, list] = {}
    for v, video in enumerate(data):
        video = check.record(video, [v], "a video {activity: ...}")
        activity = check.field(video, "activity", [v], dict, "the video's activity, an object")
        path = [v, "activity"]
        activity_id = check.text(activity, "id", path, "the activity id, a string")
        check.text(activity, "class_name", path, "the activity class, a string")
        for s, raw in enumerate(check.items(activity, "sub_activities", path, "sub-activities")):
            where = [*path, "sub_activities", s]
            raw = check.record(raw, where, "a sub-activity")
            sub_id = check.text(raw, "id", where, "the sub-activity id, a string")
            if sub_id in seen:
                check.fail([*where, "id"], f"sub-activity id {sub_id!r} already appears at {json_path(seen[sub_id])}")
            seen[sub_id] = [*where, "id"]
            class_name = check.text(raw, "class_name", where, "the sub-activity class, a string")
            known: dict[str, tuple[str, bool, list]] = {}
            interactions = [_interaction(check, item, [*where, "higher_order_interactions", i], known)
                            for i, item in enumerate(check.items(raw, "higher_order_interactions", where,
                                                                 "higher-order interactions"))]
            interactions.sort(key=lambda x: x.time)  # stable: equal times keep the file's order
            out.append(SubActivity(activity_id, sub_id, clean_class_name(class_name), tuple(interactions)))
    return out


def load_annotations(path: str | Path) -> list[SubActivity]:
    """Read and check an annotation file (:func:`parse_annotations`)."""
    data = read_json(path, SourceError, folder="is a folder; give the annotation file (anns.json)",
                     binary="not a text file (MOMA annotations are JSON)", limit=MAX_DATA_BYTES)
    return parse_annotations(data, str(path))


def convert(sub_activities: Iterable[SubActivity], seed: int = 0) -> list[Sequence]:
    """One sequence per sub-activity with at least one non-empty interaction, in file order."""
    sub_activities = list(sub_activities)
    splits = split_by_hash(sorted({s.activity_id for s in sub_activities}), seed=seed)
    sequences = []
    for sub in sub_activities:
        frames = drop_repeats(keyframe(x) for x in sub.interactions if x.entities)
        if frames:
            sequences.append(Sequence(f"moma/{sub.activity_id}/{sub.id}", splits[sub.activity_id],
                                      Snippet(sub.class_name, VENUE, frames, source=SOURCE)))
    return sequences
