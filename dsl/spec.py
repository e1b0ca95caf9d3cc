"""The checked venue spec: load YAML, validate its layout, parse and type-check every expression.

``load_spec(path)`` returns a :class:`Spec` or raises one :class:`~dsl.errors.SpecError` that names
the file, line and column of the first problem. Everything that can be checked without keyframes is
checked here: layout and types (JSON Schema), names of kinds, roles, categories, sides and anchors,
and the type of every expression for every pair of categories a template may apply to.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib import resources
from pathlib import Path

import jsonschema

from dsl import ast
from dsl.descriptions import ANCHORS, DescriptionRule, defaults_for, rules_for
from dsl.errors import SpecError, did_you_mean
from dsl.geometry import (
    Anchor,
    Band,
    Door,
    Footprint,
    LiePlace,
    LyingBody,
    Room,
    Surface,
    chord,
    outline_points,
    outline_problem,
    point_in_polygon,
    polygon_covers,
    polygons_meet,
)
from dsl.parser import parse_condition, parse_expression
from dsl.signatures import (
    ATTRIBUTES,
    CONSTANTS,
    FUNCTIONS,
    NAMES,
    NEGATION,
    OPERATORS,
    POINT,
    SCALAR,
    SHAPE,
    VECTOR,
    describe_signatures,
    match_call,
)
from dsl.source import Document, format_path, load_document
from snippet import guard
from snippet.errors import UserError

MAX_SPEC_BYTES = 4 * 1024 * 1024  # the largest shipped spec is under 40 kB

FORMAT = "activity-snippets/spec"
KIND_LABELS = {
    "character": frozenset({"character"}),
    "furniture": frozenset({"object", "furniture"}),
    "item": frozenset({"object", "item", "graspable", "movable"}),
}
ALL_KIND_LABELS = frozenset().union(*KIND_LABELS.values())
EDGE_TESTS = ("had", "has", "will")
# a template's tolerance when it declares none: metres of distance beyond λD (a cost of 0.01, as the solver
# has always counted a position as met), degrees of turn
DEFAULT_TOLERANCE = {"position": -math.log(0.99), "orientation": 15.0}
# a placement orientation (a fixture square to its wall) is met within 3 degrees unless it says otherwise: furniture
# 10 degrees off its wall looks askew, where a person 10 degrees off whom they face does not
PLACEMENT_ORIENTATION_TOLERANCE = 3.0

WALKING_CLEARANCE = 0.05  # metres between two characters' torsos while one walks, when the spec sets none
# metres a passage between two fixtures is wider than the widest torso plus the walking clearance, when the spec
# sets no `walking: passage`: the animation's paths keep a little off the furniture (app.animation.walking_cost)
PASSAGE_MARGIN = 0.05


def labels_of(categories: dict) -> frozenset[str]:
    """Every label an ``is`` (or a description rule's ``except``) may name: the kinds' and each category's."""
    return frozenset(ALL_KIND_LABELS).union(*(c.labels for c in categories.values()))

@dataclass(frozen=True, eq=False)
class Category:
    """A node category with its kind, roles and geometry (compared and hashed by identity)."""

    name: str
    kind: str  # "character" | "furniture" | "item"
    roles: frozenset[str]
    footprint: Footprint
    bands: tuple[Band, ...]
    tops: dict[str, Surface]
    sides: dict[str, tuple[tuple[float, float], ...]]
    seat: Anchor | None = None
    head: Anchor | None = None
    hand: Anchor | None = None
    produces: frozenset[str] = frozenset()  # item categories this one is a source of (dispenser, pot)
    hands: tuple[Anchor, ...] = ()  # a character's hands, the first is ``hand``: where held items go, in turn
    stacks: bool = False  # items of this category attached to one parent may overlap each other (a pile of menus)
    lie: LiePlace | None = None  # furniture: a place to lie (a bed), where a `lie` attachment lays a character
    lying: LyingBody | None = None  # characters: the body lying down (declared, or from the standing bands)
    seats: tuple[Anchor, ...] = ()  # every seat, the first is ``seat``: where sitters go, in turn (a sofa for three)

    @cached_property  # read for every category pair a condition is evaluated for: built once
    def labels(self) -> frozenset[str]:
        """What ``u is X`` accepts for this category: its name, its kind's labels and its roles."""
        return frozenset({self.name}) | KIND_LABELS[self.kind] | self.roles

    @property
    def is_character(self) -> bool:
        return self.kind == "character"

    @property
    def shares(self) -> bool:
        """Whether what rests on or in this category may overlap: one of its tops ``shares`` (a mixing bowl)."""
        return any(top.shares for top in self.tops.values())

    @property
    def radius(self) -> float:
        return self.footprint.bounding_radius()

    @property
    def torso(self) -> Band | None:
        """The band a character's body is judged and drawn by between keyframes: the band named ``torso``, else its
        widest; None without bands."""
        named = [b for b in self.bands if b.name == "torso"]
        if named:
            return named[0]
        return max(self.bands, key=lambda b: b.footprint.bounding_radius(), default=None)

    @property
    def height(self) -> float:
        heights = [b.high for b in self.bands] + [s.height for s in self.tops.values()]
        if self.head:
            heights.append(self.head.height)
        return max(heights, default=0.0)

    @property
    def clearance(self) -> float:
        """The free height under the category: where the lowest of its bands that do not stand on the floor
        starts (a table's top at 0.7 m over its legs); its height where every band stands on the floor. What
        stands on the floor (legs, a pedestal, a solid body) is an obstacle the colliders keep things under it
        clear of."""
        raised = [b.low for b in self.bands if b.low > 0.0]
        return min(raised) if raised else self.height

    def has(self, need: str | None) -> bool:
        return need is None or bool(getattr(self, need))

    @cached_property
    def lying_posture(self) -> Category:
        """The character lying down, as the solver and the constraints see it wherever a ``lie`` attachment lays
        it on a bed: the same category (name, kind, roles) whose footprint and only band are its lying body
        (:class:`~dsl.geometry.LyingBody`, from the mattress up) and whose head and hands are where they lie, in
        the lying frame (its position the body's centre, its yaw towards its feet). Itself for a category that
        cannot lie (no ``lying`` body).

        >>> man = parse_spec("format: activity-snippets/spec\\nversion: 1\\nvenue: v\\nnodes:\\n"
        ...                  "  man: {kind: character, lying: {length: 1.8, width: 0.5, depth: 0.2}}\\n"
        ...                  "edges: {e: {reverse: f}}\\n", "v.yaml").categories["man"]
        >>> lying = man.lying_posture
        >>> lying.name, lying.footprint.size, [(b.name, b.low, b.high) for b in lying.bands]
        ('man', (1.8, 0.5), [('body', 0.0, 0.2)])
        >>> lying.head                                         # 1.6 m up on the standing body: behind the centre
        Anchor(height=0.15, offset=(-0.7, 0.0))
        """
        if self.lying is None:
            return self
        body = self.lying
        outline = body.footprint()
        return replace(self, footprint=outline, bands=(Band("body", 0.0, body.depth, outline),),
                       head=None if self.head is None else body.point(self.head),
                       hand=None if self.hand is None else body.point(self.hand),
                       hands=tuple(body.point(h) for h in self.hands), lying=None)


@dataclass(frozen=True)
class Template:
    """One constraint template of an edge category (section 6.1)."""

    edge: str
    index: int
    kind: str  # "position" | "orientation" | "attachment"
    name: str
    path: tuple  # key path in the spec, for messages
    D: float = 0.0
    D_expr: ast.Node | None = None  # when D is written as a (static) expression
    lam: float = 1.0
    d: ast.Node | None = None
    s: ast.Node | None = None
    when: ast.Node | None = None
    weight: float = 1.0
    auxiliary: bool = False
    parent: str | None = None  # attachment: "u" or "v"
    anchor: str | None = None
    free: bool = False
    top: str | None = None  # attachment with anchor: top: which of the parent's tops (None: see top_meant)
    tolerance: float | None = None  # as written: metres (position) or degrees (orientation); None: the default
    at_least: bool = False  # a position template met while d >= D / λ (u keeps away from v), not d <= λD
    between: bool = False  # a placement template of two keyframes: v is u in the keyframe before
    source: dict = field(default_factory=dict, compare=False, repr=False)  # the text as written

    @property
    def key(self) -> str:
        return f"{self.edge}/{self.name}"

    @property
    def met_within(self) -> float:
        """The tolerance in the template's own unit: metres beyond λD (position), degrees (orientation)."""
        if self.tolerance is not None:
            return self.tolerance
        return DEFAULT_TOLERANCE[self.kind] if self.kind in DEFAULT_TOLERANCE else 0.0

    @property
    def cost_tolerance(self) -> float:
        """The largest cost (Eq. 6 or Eq. 7, at λ = 1) at which the constraint counts as met: a position
        ``tolerance`` of t metres is ``1 - exp(-t)`` (d at most t beyond λD, or with ``at least`` at most t short of
        D / λ), an orientation one of a
        degrees ``(1 - cos a) / 2`` (s at least cos a). Without one: 0.01 and 15 degrees."""
        if self.kind == "position":
            return 0.01 if self.tolerance is None else -math.expm1(-self.tolerance)
        if self.kind == "orientation":
            return (1.0 - math.cos(math.radians(self.met_within))) / 2.0
        return 0.0


@dataclass(frozen=True)
class EdgeCategory:
    name: str
    is_self: bool
    reverse: str | None
    templates: tuple[Template, ...]
    when: ast.Node | None = None  # which (u, v) pairs the category may connect
    description: str = ""
    # the spec's own `gesture:` (None: DEFAULT_GESTURES by the name; a motion of NO_GESTURE: none at all)
    gesture: Gesture | None = None


# What a status (or an interaction, for its source) makes a character's arms do in the exported bodies
# (app.export.skeleton): a motion of this vocabulary, on an arm, over a cycle of `period` seconds.
GESTURE_MOTIONS = ("to mouth", "stir", "chop", "cut", "point", "present", "talk", "wave", "raise hand", "clap",
                   "write", "pour", "shake", "read")
GESTURE_ARMS = ("right", "left")
NO_GESTURE = "none"


@dataclass(frozen=True)
class Gesture:
    """An arm cycle: ``motion`` (one of :data:`GESTURE_MOTIONS`), the ``arm`` doing it (two-handed motions use
    both) and the seconds of one ``period``."""

    motion: str
    arm: str = "right"
    period: float = 2.0


# the gestures of the shipped venues' statuses and interactions, by name; a spec's `gesture:` keys add to them or
# replace them (`gesture: none` for none)
DEFAULT_GESTURES: dict[str, Gesture] = {
    "eating": Gesture("to mouth", "right", 3.0), "drinking": Gesture("to mouth", "left", 4.0),
    "ordering": Gesture("talk", "right", 2.0), "pouring": Gesture("pour", "right", 2.0),
    "cooking": Gesture("stir", "right", 1.5), "chopping": Gesture("chop", "right", 0.5),
    "presenting": Gesture("present", "right", 2.5), "pointing": Gesture("point", "right", 2.0),
    "raising hand": Gesture("raise hand", "right", 2.0), "clapping": Gesture("clap", "right", 0.5),
    "cutting": Gesture("cut", "right", 1.0), "combing": Gesture("cut", "right", 1.5),
    "applying gel": Gesture("cut", "right", 2.0), "cutting hair": Gesture("cut", "right", 1.0),
    "greeting": Gesture("wave", "right", 1.0), "writing": Gesture("write", "right", 1.0),
    "reading": Gesture("read", "right", 4.0), "shaking": Gesture("shake", "right", 0.4),
    "talk to": Gesture("talk", "right", 2.0), "talking": Gesture("talk", "right", 2.0),
}


@dataclass(frozen=True)
class SideRule:
    edges: frozenset[str] | None
    when: ast.Node
    side: str
    path: tuple


@dataclass(frozen=True)
class RegionRule:
    edges: frozenset[str] | None
    when: ast.Node
    point: str
    path: tuple


# the placement rule that keeps every footprint inside a room of its own outline (_Checker.inside_outline): its
# edge name in listings and the solver's, and its weight (as a collision's: ten per metre of overhang, near zero)
INSIDE_OUTLINE = "inside the room"
INSIDE_OUTLINE_WEIGHT = 10.0
# the name in a surface rule's `on` that stands for the room's floor rather than a category or role
FLOOR = "floor"
# the anchors of an attachment that puts its child on the floor: anywhere in the room, or within the parent's
# footprint; besides dsl.descriptions' ANCHORS (seat, hand, top, position)
FLOOR_ANCHORS = ("floor", "under")
# the anchor of an attachment that lays a character on a furniture's place to lie (a bed)
LIE = "lie"
# the anchors only a spec that uses them speaks of (its messages name them), besides ANCHORS
OWN_ANCHORS = (*FLOOR_ANCHORS, LIE)
# the default description rule that a floor link counts in too: what rests on the floor is not also held or on a top
ONE_PLACE = "held, or on or in one thing"


@dataclass(frozen=True)
class SurfaceRule:
    """Where an item nobody holds may rest (``rules.surfaces``): the tops of the categories or roles ``on`` names
    (furniture, or items with tops: a plate), only those named ``tops`` where the rule gives them, and the room's
    floor where ``on`` names ``floor``."""

    when: ast.Node
    on: tuple[str, ...]
    path: tuple
    tops: tuple[str, ...] | None = None

    @property
    def floor(self) -> bool:
        return FLOOR in self.on


@dataclass(frozen=True)
class ImplicitRule:
    name: str
    when: ast.Node
    add: str
    path: tuple
    via: str | None = None  # u stands in for w, the source of an edge w -> u of this category: had/has/will test w -> v


@dataclass(frozen=True)
class PlacementRule:
    """Where an instance stands on its own, whatever its edges (``placement:``): a shelf with its back to a
    wall, a counter square to the room. Its templates are position and orientation templates of u alone, or, with
    ``between keyframes``, of u and v, the same instance in the keyframe before (a waiter walks at most so far)."""

    name: str
    when: ast.Node | None
    templates: tuple[Template, ...]
    path: tuple


# (when: had|has|will, category[, anyone][, others]) -> known truth or None; ``anyone``: an edge from u to any
# node; ``others``: an edge from any node but u to v
EdgeFacts = Callable[..., bool | None]


def _unknown_facts(when: str, category: str, anyone: bool = False, others: bool = False) -> None:
    return None


@dataclass(frozen=True)
class Spec:
    """A checked venue spec."""

    path: str
    venue: str
    description: str
    room_size: tuple[float, float]
    center: str | None
    categories: dict[str, Category]
    edges: dict[str, EdgeCategory]
    side_rules: tuple[SideRule, ...]
    region_rules: tuple[RegionRule, ...]
    surface_rules: tuple[SurfaceRule, ...]
    implicit: tuple[ImplicitRule, ...]
    document: Document = field(compare=False, repr=False)
    # what a keyframe description must obey: the defaults that apply here and the spec's own `descriptions`
    description_rules: tuple[DescriptionRule, ...] = ()
    # metres every walker keeps between its torso and another character's (the spec's `walking: clearance`)
    walking_clearance: float = WALKING_CLEARANCE
    # metres a gap between two fixtures must be to be a passage (the spec's `walking: passage`; None: the widest
    # torso, the clearance and PASSAGE_MARGIN, see passage_width; 0: no passage rule)
    walking_passage: float | None = None
    placement: tuple[PlacementRule, ...] = ()
    room: Room | None = None  # the floor, its walls and doors (room_size is its size)

    def __post_init__(self):
        if self.room is None:
            object.__setattr__(self, "room", Room(self.room_size))

    def gesture_of(self, edge: str) -> Gesture | None:
        """What the edge category ``edge`` makes a character's arms do (its source's, for an interaction): the
        spec's ``gesture:``, else the default of its name (:data:`DEFAULT_GESTURES`); None for none.

        >>> spec = load_spec("specs/restaurant.yaml")
        >>> spec.gesture_of("eating"), spec.gesture_of("walking")
        (Gesture(motion='to mouth', arm='right', period=3.0), None)
        """
        category = self.edges.get(edge)
        own = category.gesture if category is not None else None
        if own is not None:
            return None if own.motion == NO_GESTURE else own
        return DEFAULT_GESTURES.get(edge)

    def passage_width(self) -> float:
        """The narrowest gap a walker passes through between two fixtures (``walking: passage``), in metres: by
        default the widest character's torso (its ``torso`` band, else its widest) across, the walking clearance
        and ``PASSAGE_MARGIN``. The solver closes a narrower gap or opens it to this (docs/spec-language.md,
        "Passages"); 0 when the spec turns the rule off or has no characters.

        >>> from snippet.resources import shipped_spec
        >>> round(load_spec(shipped_spec("kitchen")).passage_width(), 3)   # 2 x 0.2 m torso, 0.05 m clearance, 0.05
        0.5
        """
        if self.walking_passage is not None:
            return self.walking_passage
        torsos = []
        for category in self.categories.values():
            if category.is_character and category.bands:
                named = [b for b in category.bands if b.name == "torso"]
                band = named[0] if named else max(category.bands, key=lambda b: b.footprint.bounding_radius())
                torsos.append(band.footprint.bounding_radius())
        if not torsos:
            return 0.0
        return 2 * max(torsos) + self.walking_clearance + PASSAGE_MARGIN

    def placement_for(self, category: Category) -> list[Template]:
        """The placement templates that apply to instances of a category, rule by rule."""
        return [t for rule in self.placement if self.condition(rule.when, category, category) is not False
                for t in rule.templates if self.condition(t.when, category, category) is not False]

    @property
    def templates(self) -> list[Template]:
        return [t for e in self.edges.values() for t in e.templates]

    @cached_property
    def labels(self) -> frozenset[str]:
        """Every label a condition's ``is`` may name."""
        return labels_of(self.categories)

    def error(self, path, message: str, node: ast.Node | None = None) -> SpecError:
        if node is not None:  # in the file the expression was written in (a base spec's, for an inherited one)
            document = self.document.locate(path or ())[0]
            return SpecError(message, document.path, node.line, node.column, document.text)
        return self.document.error(path, message)

    # -- semantics shared by the checker and the compiler ----------------------------------------------

    def condition(self, cond: ast.Node | None, u: Category, v: Category,
                  facts: EdgeFacts = _unknown_facts) -> bool | None:
        """Evaluate a condition for a pair of categories: True, False, or None when it depends on
        edges that ``facts`` does not know (three-valued logic)."""
        if cond is None:
            return True
        if isinstance(cond, ast.Const):
            return cond.value
        if isinstance(cond, ast.Is):
            category = u if cond.subject == "u" else v
            return (cond.label in category.labels) != cond.negated
        if isinstance(cond, ast.EdgeTest):
            if cond.target == "others":
                return facts(cond.when, cond.category, others=True)
            return facts(cond.when, cond.category) if cond.target == "v" else facts(cond.when, cond.category, True)
        if isinstance(cond, ast.Not):
            inner = self.condition(cond.operand, u, v, facts)
            return None if inner is None else not inner
        left = self.condition(cond.left, u, v, facts)
        right = self.condition(cond.right, u, v, facts)
        if cond.op == "and":
            if left is False or right is False:
                return False
            return None if left is None or right is None else True
        if left is True or right is True:
            return True
        return None if left is None or right is None else False

    def may_connect(self, edge: EdgeCategory, u: Category, v: Category) -> bool:
        return self.condition(edge.when, u, v) is not False

    def bind(self, template: Template, u: Category, v: Category,
             facts: EdgeFacts = _unknown_facts) -> tuple[ast.Node | None, ast.Node | None]:
        """The template's ``d`` and ``s`` for this pair after the side and region rules.

        The first matching side rule narrows ``v.boundary`` to ``v.side(...)``; the first matching
        region rule turns ``v.position`` into ``v.head`` (or hand, seat).
        """
        side = next((r.side for r in self.side_rules if (r.edges is None or template.edge in r.edges)
                     and self.condition(r.when, u, v, facts)), None)
        point = next((r.point for r in self.region_rules if (r.edges is None or template.edge in r.edges)
                      and self.condition(r.when, u, v, facts)), None)
        if side is None and point in (None, "position"):
            return template.d, template.s

        def rewrite(node):
            if node is None:
                return None
            if isinstance(node, ast.Attr):
                is_v = isinstance(node.target, ast.Name) and node.target.name == "v"
                if is_v and side and node.name in ("boundary", "footprint"):
                    return replace(node, name="side", label=side)
                if is_v and point not in (None, "position") and node.name in ("position", "p"):
                    return replace(node, name=point)
                return node
            if isinstance(node, ast.Call):
                return replace(node, args=tuple(rewrite(a) for a in node.args))
            if isinstance(node, ast.BinOp):
                return replace(node, left=rewrite(node.left), right=rewrite(node.right))
            if isinstance(node, ast.Neg):
                return replace(node, operand=rewrite(node.operand))
            return node

        return rewrite(template.d), rewrite(template.s)

    def pairs(self, edge: EdgeCategory, template: Template | None = None) -> Iterable[tuple[Category, Category]]:
        """Category pairs an edge (and a template of it) may apply to."""
        for u in self.categories.values():
            for v in self.categories.values():
                if not self.may_connect(edge, u, v):
                    continue
                if template is not None and self.condition(template.when, u, v) is False:
                    continue
                yield u, v

    def surfaces_for(self, item: Category) -> list[str]:
        """Categories whose top surfaces an unattached item may rest on: those the first surface rule that
        applies to it names (furniture, or items with tops: food on a plate) that have a top it allows; without
        such a rule, every furniture category with a top.

        >>> spec = parse_spec("format: activity-snippets/spec\\nversion: 1\\nvenue: v\\nnodes:\\n"
        ...                   "  table: {kind: furniture, footprint: {box: [1, 1]}, tops: {top: {height: 0.75}}}\\n"
        ...                   "  plate: {kind: item, footprint: {circle: 0.13}, tops: {top: {height: 0.02}}}\\n"
        ...                   "  food: {kind: item, footprint: {circle: 0.1}}\\nedges: {e: {reverse: f}}\\n"
        ...                   "rules: {surfaces: [{when: u is food, on: [plate, table]}]}\\n", "v.yaml")
        >>> spec.surfaces_for(spec.categories["food"]), spec.surfaces_for(spec.categories["plate"])
        (['table', 'plate'], ['table'])
        """
        rule = self._surface_rule(item)
        if rule is None:
            return [c.name for c in self.categories.values() if c.kind == "furniture" and c.tops]
        return [c.name for c in self.categories.values() if c.kind in ("furniture", "item") and c.labels & set(rule.on)
                and self.tops_for(item, c)]

    def tops_for(self, item: Category, holder: Category) -> list[str]:
        """The names of the tops of ``holder`` an unattached item may rest on, in the holder's order: those the
        item's surface rule names in ``tops`` (every top where it names none, or where no rule applies)."""
        rule = self._surface_rule(item)
        if rule is None or rule.tops is None:
            return list(holder.tops)
        return [name for name in holder.tops if name in rule.tops]

    def floor_for(self, item: Category) -> bool:
        """Whether an unattached item may rest on the floor: the first surface rule that applies to it names
        ``floor`` in its ``on`` (without one, an item rests on a furniture top).

        >>> spec = parse_spec("format: activity-snippets/spec\\nversion: 1\\nvenue: v\\nnodes:\\n"
        ...                   "  bowl: {kind: item, footprint: {circle: 0.1}}\\nedges: {e: {reverse: f}}\\n"
        ...                   "rules: {surfaces: [{when: u is bowl, on: [floor]}]}\\n", "v.yaml")
        >>> spec.floor_for(spec.categories["bowl"]), spec.surfaces_for(spec.categories["bowl"])
        (True, [])
        """
        rule = self._surface_rule(item)
        return rule is not None and rule.floor

    def _surface_rule(self, item: Category) -> SurfaceRule | None:
        """The first surface rule whose ``when`` holds for the item (u and v both the item), if any."""
        return next((rule for rule in self.surface_rules if self.condition(rule.when, item, item)), None)


# -- loading --------------------------------------------------------------------------------------------


def load_spec(path: str | Path) -> Spec:
    """Load and check a venue spec file.

    Examples
    --------
    >>> spec = load_spec("specs/restaurant.yaml")
    >>> spec.categories["table"].kind, spec.edges["look at"].reverse
    ('furniture', 'looked at by')
    """
    path = Path(path)
    try:  # a regular file of at most 4 MB (snippet.guard): a spec linked to /dev/zero is refused, not read
        text = guard.read_text(path, UserError, limit=MAX_SPEC_BYTES)
    except UserError as error:
        problem = str(error).removeprefix(f"{path}: ")
        raise SpecError("no such spec file" if problem == "no such file" else
                        f"cannot read the spec: {problem.removeprefix('cannot read: ')}", str(path)) from None
    return parse_spec(text, str(path))


def parse_spec(text: str, path: str = "<spec>") -> Spec:
    """Check spec text; see :func:`load_spec`. A spec that ``extends`` another is checked merged with it."""
    document = load_document(text, path)
    _validate_layout(document)
    return _Checker(_extended(document, ())).build()


# -- extends: one spec built on another ------------------------------------------------------------------------
# What a spec takes from the one it extends, and how its own entries combine with the base's:
#   by key (its own entry replaces the base's of that key, new keys come after the base's): nodes, edges, and the
#     keys of characters, room and walking (characters' hand and hands replace each other);
#   by name (its own rule replaces the base's of that name in place, the others come after): descriptions,
#     implicit, placement;
#   its own first (the first matching rule decides, so its own win): rules.sides, rules.regions, rules.surfaces.
# format, version, venue and description are the spec's own.
BY_KEY = ("nodes", "edges", "characters", "room", "walking")
BY_NAME = ("descriptions", "implicit", "placement")
RULE_LISTS = ("sides", "regions", "surfaces")


def _extended(document: Document, chain: tuple[tuple[str, str], ...]) -> Document:
    """The document merged with the spec it ``extends`` (and that one's base, and so on), or itself. ``chain``
    holds the (resolved, shown) paths of the specs that extend this one, to refuse a cycle."""
    name = document.data.get("extends")
    if name is None:
        return document
    chain = (*chain, (_resolved(document.path), document.path))
    folder = Path(".") if document.path.startswith("<") else Path(document.path).parent
    base_path = Path(os.path.normpath(folder / name))
    resolved = [key for key, _ in chain]
    if _resolved(str(base_path)) in resolved:
        shown = [path for _, path in chain[resolved.index(_resolved(str(base_path))):]]
        raise document.error(("extends",), f"a cycle of extends: {' extends '.join([*shown, str(base_path)])}")
    try:  # the project's guarded reader, as for any spec: a regular file of at most 4 MB
        text = guard.read_text(base_path, UserError, limit=MAX_SPEC_BYTES)
    except UserError as error:
        problem = str(error).removeprefix(f"{base_path}: ")
        if problem == "no such file":
            near = sorted(p.name for p in base_path.parent.glob("*.yaml") if _resolved(str(p)) not in resolved) \
                if base_path.parent.is_dir() else []  # the specs there, but not one that would make a cycle
            hint = f"; {did_you_mean(base_path.name, near)}" if near else ""
            raise document.error(("extends",), f"no such spec file {name!r} (looked for {base_path}, the path is "
                                 f"relative to this spec's folder){hint}") from None
        raise document.error(("extends",), f"cannot read the spec {name!r}: "
                             f"{problem.removeprefix('cannot read: ')}") from None
    base = load_document(text, str(base_path))
    _validate_layout(base)
    return _merge(_extended(base, chain), document)


def _resolved(path: str) -> str:
    return path if path.startswith("<") else str(Path(path).resolve())


def _merge(base: Document, own: Document) -> Document:
    """One document of a base spec's data and an extending spec's, remembering where each entry came from."""
    data: dict = {key: value for key, value in own.data.items() if key not in (*BY_KEY, *BY_NAME, "rules")}
    sources: dict = {}

    def take(path, document, where):
        sources[path] = (document, where)  # own entries too: their path may differ from the one in their file

    for section in BY_KEY:
        mine, theirs = own.data.get(section), base.data.get(section)
        if mine is None and theirs is None:
            continue
        merged: dict = {}
        for key, value in (theirs or {}).items():
            if section == "characters" and key in ("hand", "hands") and {"hand", "hands"} & set(mine or {}):
                continue  # the spec's own hands replace the base's, whichever way either declares them
            if section == "room" and key in ("size", "outline") and {"size", "outline"} & set(mine or {}):
                continue  # the spec's own floor replaces the base's, a rectangle's size or an outline
            merged[key] = value
            take((section, key), base, (section, key))
        for key, value in (mine or {}).items():
            merged[key] = value
            take((section, key), own, (section, key))
        data[section] = merged
    for section in BY_NAME:
        mine, theirs = own.data.get(section, []), base.data.get(section, [])
        if not mine and not theirs:
            continue
        names = {entry["name"]: j for j, entry in enumerate(mine)}
        merged, origins = [], []
        for j, entry in enumerate(theirs):
            if entry["name"] in names:
                k = names.pop(entry["name"])
                merged.append(mine[k])
                origins.append((own, (section, k)))
            else:
                merged.append(entry)
                origins.append((base, (section, j)))
        for k in names.values():
            merged.append(mine[k])
            origins.append((own, (section, k)))
        data[section] = merged
        for i, origin in enumerate(origins):
            take((section, i), *origin)
    rules = {}
    for section in RULE_LISTS:
        mine = own.data.get("rules", {}).get(section, [])
        theirs = base.data.get("rules", {}).get(section, [])
        if not mine and not theirs:
            continue
        rules[section] = [*mine, *theirs]
        for i in range(len(mine)):
            take(("rules", section, i), own, ("rules", section, i))
        for j in range(len(theirs)):
            take(("rules", section, len(mine) + j), base, ("rules", section, j))
    if rules:
        data["rules"] = rules
    return Document(own.path, own.text, data, sources=sources, own=own)


def _spec_schema() -> dict:
    return json.loads(resources.files("dsl").joinpath("schemas/spec.schema.json").read_text())


_VALIDATOR = None


def _validate_layout(document: Document) -> None:
    global _VALIDATOR
    if _VALIDATOR is None:
        _VALIDATOR = jsonschema.Draft202012Validator(_spec_schema())
    errors = sorted(_VALIDATOR.iter_errors(document.data), key=lambda e: (len(e.absolute_path), e.path))
    if not errors:
        return
    # the deepest, earliest error explains most
    error = min(errors, key=lambda e: (document.place(tuple(e.absolute_path)).line, -len(e.absolute_path)))
    raise _layout_error(document, error)


def _layout_error(document: Document, error: jsonschema.ValidationError) -> SpecError:
    path = tuple(error.absolute_path)
    schema = error.schema
    if error.validator == "additionalProperties":
        allowed = sorted(schema.get("properties", {}))
        extra = sorted(set(error.instance) - set(allowed))
        if extra and allowed:
            return document.error(path + (extra[0],), f"unknown key {extra[0]!r}; "
                                  f"{did_you_mean(extra[0], allowed)}", key=True)
    if error.validator == "required":
        missing = error.message.split("'")[1] if "'" in error.message else error.message
        return document.error(path, f"missing key {missing!r}", key=True)
    if error.validator == "enum":
        return document.error(path, f"{error.instance!r} is not allowed; "
                              f"{did_you_mean(str(error.instance), map(str, schema['enum']))}")
    if error.validator == "const":
        return document.error(path, f"must be {schema['const']!r}, not {error.instance!r}")
    if error.validator == "type":
        expected = schema["type"]
        expected = " or ".join(expected) if isinstance(expected, list) else expected
        return document.error(path, f"expected {_a(expected)}, got {_json_type(error.instance)}")
    if error.validator in ("minProperties", "maxProperties") and path and path[-1] == "footprint" or \
            error.validator in ("minProperties", "maxProperties") and "box" in schema.get("properties", {}):
        return document.error(path, "a footprint is exactly one of: box: [x, y], circle: r, polygon: [[x, y], ...]")
    return document.error(path, error.message)


def _a(word: str) -> str:
    return ("an " if word[0] in "aeiou" else "a ") + word


def _json_type(value) -> str:
    return {dict: "a mapping", list: "a list", str: "text", bool: "true/false", int: "a number",
            float: "a number", type(None): "nothing"}.get(type(value), type(value).__name__)


def _footprint(data: dict, offset=(0.0, 0.0)) -> Footprint:
    offset = tuple(map(float, offset))
    if "box" in data:
        return Footprint("box", size=tuple(map(float, data["box"])), offset=offset)
    if "circle" in data:
        return Footprint("circle", radius=float(data["circle"]), offset=offset)
    return Footprint("polygon", vertices=tuple(tuple(map(float, p)) for p in data["polygon"]), offset=offset)


def _mirror_pair(hand: Anchor) -> tuple[Anchor, Anchor]:
    """A hand and its mirror image across the body's forward axis (a right hand and the left one)."""
    return hand, Anchor(hand.height, (hand.offset[0], -hand.offset[1]))


LYING_DEPTH = 0.25  # metres from the mattress to the top of a body lying on its back, when the spec gives none
HEAD_TOP = 0.1  # metres from the head point to the top of the head: a lying body's length reaches there


def _lying_body(data: dict, bands: tuple[Band, ...], head: Anchor | None) -> LyingBody:
    """A character's lying body: its ``lying`` as declared, the rest from its standing body: as long as it is
    tall (to the top of its head), as wide as its widest band, ``LYING_DEPTH`` deep."""
    tall = max([b.high for b in bands] + ([head.height + HEAD_TOP] if head is not None else []))
    wide = 2 * max(_half_width(b.footprint) for b in bands)
    return LyingBody(float(data.get("length", round(tall, 9))), float(data.get("width", round(wide, 9))),
                     float(data.get("depth", LYING_DEPTH)))


def _half_width(footprint: Footprint) -> float:
    """How far a footprint reaches to the left or right of its owner's forward axis."""
    if footprint.shape == "circle":
        return abs(footprint.offset[1]) + footprint.radius
    return max(abs(y) for _, y in footprint.polygon())


def _inside(footprint: Footprint, point) -> bool:
    """Whether a point of the local frame lies within a footprint (on its edge counts)."""
    if footprint.shape == "circle":
        return math.dist(point, footprint.offset) <= footprint.radius + 1e-9
    return point_in_polygon(point, footprint.polygon())


def _anchor(data: dict | None) -> Anchor | None:
    if data is None:
        return None
    return Anchor(float(data["height"]), tuple(map(float, data.get("offset", (0.0, 0.0)))))


class _Checker:
    def __init__(self, document: Document):
        self.doc = document
        self.data = document.data

    def error(self, path, message, node: ast.Node | None = None) -> SpecError:
        if node is not None:  # at the node inside the expression, named by the expression's key path in its file
            document, where = self.doc.locate(path)
            return SpecError(f"{format_path(where)}: {message}" if where else message, document.path, node.line,
                             node.column, document.text)
        return self.doc.error(path, message)

    def expression(self, path) -> ast.Node:
        return self._parse(parse_expression, path, _get(self.data, path))

    def cond(self, path) -> ast.Node | None:
        text = _get(self.data, path, None)
        return None if text is None else self._parse(parse_condition, path, text)

    def _parse(self, parse, path, text) -> ast.Node:
        try:
            return parse(text, self.doc.origin(path))
        except SpecError as error:
            raise SpecError(f"{format_path(path)}: {error.message}", error.path, error.line, error.column,
                            error.source) from None

    # -- building ---------------------------------------------------------------------------------------

    def build(self) -> Spec:
        data = self.data
        categories = {name: self.category(name) for name in data["nodes"]}
        self.categories = categories
        self.check_produces()
        edges = {name: self.edge(name) for name in data["edges"]}
        self.edges = edges
        self.check_reverse_names(edges)
        rules = data.get("rules", {})
        room = self.room(data.get("room", {}))
        size = room.size
        spec = Spec(
            path=self.doc.path, venue=data["venue"], description=data.get("description", ""),
            room_size=size, center=data.get("room", {}).get("center"),
            categories=categories, edges=edges,
            side_rules=tuple(SideRule(self.names(("rules", "sides", i, "edges")),
                                      self.cond(("rules", "sides", i, "when")), r["side"], ("rules", "sides", i))
                             for i, r in enumerate(rules.get("sides", []))),
            region_rules=tuple(RegionRule(self.names(("rules", "regions", i, "edges")),
                                          self.cond(("rules", "regions", i, "when")), r["point"],
                                          ("rules", "regions", i)) for i, r in enumerate(rules.get("regions", []))),
            surface_rules=tuple(SurfaceRule(self.cond(("rules", "surfaces", i, "when")), tuple(r["on"]),
                                            ("rules", "surfaces", i), tuple(r["tops"]) if "tops" in r else None)
                                for i, r in enumerate(rules.get("surfaces", []))),
            implicit=tuple(ImplicitRule(r["name"], self.cond(("implicit", i, "when")), r["add"], ("implicit", i),
                                        r.get("via")) for i, r in enumerate(data.get("implicit", []))),
            document=self.doc,
            description_rules=self.description_rules(edges),
            walking_clearance=float(data.get("walking", {}).get("clearance", WALKING_CLEARANCE)),
            walking_passage=(float(data["walking"]["passage"]) if "passage" in data.get("walking", {}) else None),
            placement=tuple(self.placement_rule(i, r) for i, r in enumerate(data.get("placement", [])))
            + self.inside_outline(room),
            room=room,
        )
        self.spec = spec
        self.check_room(spec)
        for edge in edges.values():
            self.check_condition(edge.when, ("edges", edge.name, "when"))
        # the rules first: checking a template applies them (spec.bind), so a broken rule would show up there
        self.check_rules(spec)
        for edge in edges.values():
            for template in edge.templates:
                self.check_template(edge, template)
        for rule in spec.placement:
            self.check_placement(rule)
        self.check_fits(spec)
        return spec

    def room(self, data: dict) -> Room:
        """The room: its ``size`` rectangle centred on the origin, or the simple polygon of its ``outline``."""
        doors = tuple(Door(tuple(map(float, d["at"])), float(d["width"])) for d in data.get("doors", []))
        if "outline" not in data:
            return Room(tuple(map(float, data.get("size", (10.0, 10.0)))), doors)
        if "size" in data:
            raise self.error(("room", "size"), "a room has a size (a rectangle centred on the origin) or an outline "
                             "(its corners), not both: leave out the size, the outline's extent is the room's")
        corners = tuple(tuple(map(float, p)) for p in data["outline"])
        problem = outline_problem(corners)
        if problem is not None:
            corner, message = problem
            raise self.error(("room", "outline") + (() if corner is None else (corner,)),
                             f"this outline is no room's floor: {message}")
        xs, ys = [x for x, _ in corners], [y for _, y in corners]
        room = Room((max(xs) - min(xs), max(ys) - min(ys)), doors, corners)
        if room.depth((0.0, 0.0)) <= 0.0:
            raise self.error(("room", "outline"), "the origin (0, 0) must lie inside the outline: the solver fixes "
                             "the centre furniture there; move the corners so that it does")
        return room

    def inside_outline(self, room: Room) -> tuple[PlacementRule, ...]:
        """A room of its own outline keeps every instance's footprint inside it with a placement rule of its own
        (``INSIDE_OUTLINE``): the solver's bounds are the outline's bounding box, which holds the notch of an
        L too. None for a rectangle, whose bounds are the room."""
        if not room.shaped:
            return ()
        path = ("room", "outline")
        template = Template(INSIDE_OUTLINE, 0, "position", "footprint inside the outline", path, D=0.0,
                            d=parse_expression("overhang(u.footprint, room)"), weight=INSIDE_OUTLINE_WEIGHT)
        return (PlacementRule(INSIDE_OUTLINE, None, (template,), path),)

    def placement_rule(self, index: int, data: dict) -> PlacementRule:
        path = ("placement", index)
        templates = []
        for j, t in enumerate(data["templates"]):
            if t["kind"] == "attachment":
                raise self.error(path + ("templates", j, "kind"), "a placement template is a position or an "
                                 "orientation template: an attachment needs an edge between two instances")
            template = self.template(data["name"], j, t, path + ("templates", j))
            if template.kind == "orientation" and template.tolerance is None:
                template = replace(template, tolerance=PLACEMENT_ORIENTATION_TOLERANCE)
            templates.append(template)
        return PlacementRule(data["name"], self.cond(path + ("when",)), tuple(templates), path)

    def check_placement(self, rule: PlacementRule):
        self.check_condition(rule.when, rule.path + ("when",))
        for template in rule.templates:
            self.check_condition(template.when, template.path + ("when",))
            key = "d" if template.kind == "position" else "s"
            if template.D_expr is not None:
                for c in self.categories.values():
                    self.type_of(template.D_expr, c, c, template.path + ("D",), static=True, want=SCALAR)
            for c in self.categories.values():
                if self.spec.condition(rule.when, c, c) is False or self.spec.condition(template.when, c, c) is False:
                    continue
                for node in ast.walk(template.d if key == "d" else template.s):
                    if (not template.between and isinstance(node, ast.Attr) and isinstance(node.target, ast.Name)
                            and node.target.name == "v"):
                        raise self.error(template.path + (key,), "a placement template is about u alone: write "
                                         "u, not v (or, with 'between keyframes: true', v for u in the keyframe "
                                         "before)", node)
                self.type_of(template.d if key == "d" else template.s, c, c, template.path + (key,), want=SCALAR)

    def check_fits(self, spec: Spec):
        """Everything that stands on the floor fits in the room, and every door lies on a wall."""
        hx, hy = spec.room_size[0] / 2, spec.room_size[1] / 2
        # the widest a room is: half its size for a rectangle, the deepest point of an outline's floor
        room, widest = spec.room, min(hx, hy)
        if room.shaped:
            x0, y0, x1, y1 = room.bounds
            widest = max(room.depth((x0 + (x1 - x0) * i / 40, y0 + (y1 - y0) * j / 40))
                         for i in range(41) for j in range(41))
        for name, category in self.categories.items():
            if category.kind == "item":
                continue
            extent = _floor_extent(category)
            if extent > widest and name != spec.center:
                where = (f"more than the {widest:.3g} m from the outline's deepest point to its nearest wall"
                         if room.shaped else
                         f"more than half of the {spec.room_size[0]:g} x {spec.room_size[1]:g} m room")
                raise self.error(("nodes", name, "footprint"), f"{name!r} reaches {extent:.3g} m from its centre, "
                                 f"{where}: it cannot stand in it at every turn; make the room bigger or the footprint "
                                 "smaller")
        if room.shaped and spec.center is not None and _floor_extent(spec.categories[spec.center]) > room.depth((0, 0)):
            raise self.error(("room", "center"), f"the centre {spec.center!r} stands at the origin, "
                             f"{room.depth((0, 0)):.3g} m from the outline's nearest wall, and reaches "
                             f"{_floor_extent(spec.categories[spec.center]):.3g} m from its centre: move the outline's "
                             "corners so that it fits there")
        walls = spec.room.walls()
        for i, door in enumerate(spec.room.doors):
            if spec.room.wall_of(door.at, 0.01) is None:
                where = ("room's outline (a door's centre lies on one of its edges, within 1 cm)" if room.shaped
                         else f"{spec.room_size[0]:g} x {spec.room_size[1]:g} m room (walls at x = ±{hx:g}, "
                         f"y = ±{hy:g})")
                raise self.error(("room", "doors", i, "at"), f"the door at {list(door.at)} is not on a wall of the "
                                 f"{where}")
            if door.width <= 0:
                raise self.error(("room", "doors", i, "width"), f"a door's width must be > 0, not {door.width:g}")
        if spec.room.doors and not walls.segments:
            raise self.error(("room", "doors"), "the doors leave no wall")

    def category(self, name: str) -> Category:
        data = self.data["nodes"][name]
        path = ("nodes", name)
        kind = data["kind"]
        defaults = self.data.get("characters", {}) if kind == "character" else {}
        footprint_data = data.get("footprint", defaults.get("footprint"))
        if footprint_data is None:
            if kind == "character":
                footprint_data = {"circle": 0.25}
            else:
                raise self.error(path, "missing key 'footprint' (objects need one: box, circle or polygon)")
        footprint = _footprint(footprint_data)
        if footprint.shape == "polygon":
            self.check_polygon(footprint, path + ("footprint", "polygon"))
        bands_data = data.get("bands", defaults.get("bands"))
        bands = []
        for i, band in enumerate(bands_data or []):
            if band["to"] <= band["from"]:
                bands_path = (path if "bands" in data else ("characters",)) + ("bands", i, "to")
                raise self.error(bands_path, f"a band ends above where it starts: from {band['from']} to {band['to']}")
            band_fp = _footprint(band["footprint"], band.get("offset", (0, 0))) if "footprint" in band else \
                replace(footprint, offset=tuple(map(float, band.get("offset", footprint.offset))))
            bands.append(Band(band.get("name", f"band{i}"), float(band["from"]), float(band["to"]), band_fp))
        if not bands:  # a category without bands is one solid block of its own height
            height = 1.7 if kind == "character" else 0.05 if kind == "item" else 0.75
            bands.append(Band("body", 0.0, height, footprint))
        tops = {}
        for top_name, top in data.get("tops", {}).items():
            top_fp = _footprint(top["footprint"], top.get("offset", (0, 0))) if "footprint" in top else footprint
            tops[top_name] = Surface(top_name, float(top["height"]), top_fp, bool(top.get("shares", False)),
                                     int(top["capacity"]) if "capacity" in top else None,
                                     float(top["headroom"]) if "headroom" in top else None)
        if tops and kind == "character":  # furniture (a table, a pot) and items (a tray, a plate) have tops
            raise self.error(path + ("tops",), "a character has no top surfaces: furniture and items have them")
        sides = dict(footprint.default_sides())
        for side_name, points in data.get("sides", {}).items():
            sides[side_name] = tuple(tuple(map(float, p)) for p in points)
        head = _anchor(data.get("head", defaults.get("head")))
        hands = self.hands(data, defaults, path)
        if kind == "character":
            head = head or Anchor(1.6, (0.05, 0.0))
            hands = hands or _mirror_pair(Anchor(1.0, (0.3, 0.0)))
        elif "head" in data or "hand" in data or "hands" in data:
            key = next(k for k in ("head", "hand", "hands") if k in data)
            raise self.error(path + (key,), "only characters have a head and hands")
        if data.get("stacks") and kind != "item":
            raise self.error(path + ("stacks",), "only items stack")
        lie = self.lie_place(data, path, footprint, sides) if "lie" in data else None
        lying = None
        if kind == "character":
            lying = _lying_body(data.get("lying", defaults.get("lying", {})), tuple(bands), head)
        elif "lying" in data:
            raise self.error(path + ("lying",), "only characters lie down (a 'lying' body); a bed has a 'lie'")
        seats = self.seats(data, path)
        return Category(name, kind, frozenset(data.get("roles", [])), footprint, tuple(bands), tops, sides,
                        seats[0] if seats else None, head, hands[0] if hands else None,
                        frozenset(data.get("produces", [])), hands, bool(data.get("stacks", False)), lie, lying, seats)

    def seats(self, data: dict, path) -> tuple[Anchor, ...]:
        """A category's seats: its ``seats`` (every one, in order), or its one ``seat``; empty when it has none."""
        if "seat" in data and "seats" in data:
            raise self.error(path + ("seats",), "give 'seat' (one seat) or 'seats' (every seat, the first is "
                             "v.seat), not both")
        if "seats" in data:
            return tuple(_anchor(seat) for seat in data["seats"])
        return (_anchor(data["seat"]),) if data.get("seat") is not None else ()

    def lie_place(self, data: dict, path, footprint: Footprint, sides: dict) -> LiePlace:
        """A furniture's ``lie``: its height, the point in its footprint where a lying body's centre goes, and
        the way the head lies, a side's name (from the footprint's centre towards the side's middle) or a
        direction [x, y]."""
        lie = data["lie"]
        path = path + ("lie",)
        if data["kind"] != "furniture":
            raise self.error(path, "only furniture has a place to lie (a bed, a couch)")
        offset = tuple(map(float, lie.get("offset", (0.0, 0.0))))
        if not _inside(footprint, offset):
            raise self.error(path + ("offset",) if "offset" in lie else path,
                             f"the place to lie {list(offset)} is outside the footprint: a lying body's centre goes "
                             "there")
        head = lie["head"]
        if isinstance(head, str):
            if head not in sides:
                raise self.error(path + ("head",), f"no side {head!r} to put the head at; "
                                 f"{did_you_mean(head, sides) if sides else 'the footprint has no sides'} "
                                 "(or give a direction [x, y])")
            points = sides[head]
            cx, cy = footprint.centroid()
            direction = (sum(p[0] for p in (points[0], points[-1])) / 2 - cx,
                         sum(p[1] for p in (points[0], points[-1])) / 2 - cy)
        else:
            if len(head) != 2:
                raise self.error(path + ("head",), f"the way the head lies is a side's name or a direction [x, y], "
                                 f"not {len(head)} numbers")
            direction = (float(head[0]), float(head[1]))
        length = math.hypot(*direction)
        if length < 1e-9:
            raise self.error(path + ("head",), "the way the head lies has no direction: give a side away from the "
                             "footprint's centre, or [x, y] other than [0, 0]")
        return LiePlace(float(lie["height"]), offset, (direction[0] / length + 0.0, direction[1] / length + 0.0))

    def hands(self, data: dict, defaults: dict, path) -> tuple[Anchor, ...]:
        """A character's hands: its own ``hands`` (or ``hand`` and its mirror image), else the ``characters``
        block's; empty when neither declares any."""
        for where, block in ((path, data), (("characters",), defaults)):
            if "hand" in block and "hands" in block:
                raise self.error(where + ("hands",), "give 'hand' (one hand: the other is its mirror image) or "
                                 "'hands' (every hand, the first is u.hand), not both")
            if "hands" in block:
                return tuple(_anchor(h) for h in block["hands"])
            if "hand" in block:
                return _mirror_pair(_anchor(block["hand"]))
        return ()

    def check_produces(self):
        """Every name under ``produces`` is a node category (the causality metric's sources, section 8)."""
        for name in self.data["nodes"]:
            for i, produced in enumerate(self.data["nodes"][name].get("produces", [])):
                self.check_category_name(produced, ("nodes", name, "produces", i))

    def check_polygon(self, footprint: Footprint, path):
        from dsl.geometry import signed_area
        if abs(signed_area(footprint.vertices)) < 1e-9:
            raise self.error(path, "the polygon has no area")

    def edge(self, name: str) -> EdgeCategory:
        data = self.data["edges"][name]
        path = ("edges", name)
        is_self = bool(data.get("self", False))
        if is_self:
            if "reverse" in data:
                raise self.error(path + ("reverse",), "a self (status) category has no reverse")
            if data.get("templates"):
                raise self.error(path + ("templates",), "self (status) edges drive animation labels and "
                                 "take no constraint templates (section 6.1)")
        elif "reverse" not in data:
            raise self.doc.error(path, "missing key 'reverse': an interaction category needs the name of its "
                                 "reverse category (used for message passing), or 'self: true' for a status",
                                 key=True)
        templates = []
        seen_names = set()
        raw = data.get("templates", [])
        kinds = [t.get("kind") for t in raw]
        for i, t in enumerate(raw):
            if "name" not in t:  # default names: the kind, numbered when an edge has several of it
                same = [j for j, k in enumerate(kinds) if k == t.get("kind")]
                t = {**t, "name": t.get("kind") if len(same) == 1 else f"{t.get('kind')}{same.index(i) + 1}"}
            template = self.template(name, i, t, path + ("templates", i))
            if template.between:
                raise self.doc.error(path + ("templates", i, "between keyframes"), "'between keyframes' is for "
                                     "placement templates (u now, v the same instance in the keyframe before); an "
                                     "edge's template is about two instances of one keyframe", key=True)
            if template.name in seen_names:
                raise self.error(path + ("templates", i, "name"), f"two templates named {template.name!r}")
            seen_names.add(template.name)
            templates.append(template)
        return EdgeCategory(name, is_self, data.get("reverse"), tuple(templates), self.cond(path + ("when",)),
                            data.get("description", ""), self.gesture(data.get("gesture"), path + ("gesture",)))

    def gesture(self, data, path) -> Gesture | None:
        """An edge's ``gesture:``: a motion's name, or ``{motion, arm, period}``."""
        if data is None:
            return None
        given = {"motion": data} if isinstance(data, str) else dict(data)
        motion = given["motion"]
        where = path if isinstance(data, str) else path + ("motion",)
        if motion != NO_GESTURE and motion not in GESTURE_MOTIONS:
            raise self.error(where, f"no gesture {motion!r}: {did_you_mean(motion, (*GESTURE_MOTIONS, NO_GESTURE))}")
        arm = given.get("arm", "right")
        if arm not in GESTURE_ARMS:
            raise self.error(path + ("arm",), f"no arm {arm!r}: {did_you_mean(arm, GESTURE_ARMS)}")
        return Gesture(motion, arm, float(given.get("period", 2.0)))

    def template(self, edge: str, index: int, data: dict, path) -> Template:
        kind = data["kind"]
        needs = {"position": ("D", "d"), "orientation": ("s",), "attachment": ("parent", "anchor")}[kind]
        for key in needs:
            if key not in data:
                raise self.error(path, f"missing key {key!r}: {_a(kind)} template needs {', '.join(needs)}")
        forbidden = {"position": ("s", "parent", "anchor", "free", "top"),
                     "orientation": ("D", "d", "parent", "anchor", "free", "at least", "top"),
                     "attachment": ("D", "d", "s", "lambda", "tolerance", "at least", "between keyframes")}[kind]
        for key in forbidden:
            if key in data:
                raise self.doc.error(path + (key,), f"{_a(kind)} template takes no {key!r}", key=True)
        D, D_expr = 0.0, None
        if "D" in data:
            if isinstance(data["D"], str):
                D_expr = self.expression(path + ("D",))
            else:
                D = float(data["D"])
                if D < 0:
                    raise self.error(path + ("D",), f"the target distance D must be >= 0, not {D}")
        at_least = bool(data.get("at least", False))
        if at_least and D_expr is None and D == 0:
            raise self.error(path + ("D",), "with 'at least: true' the template is met while d >= D, which a "
                             "distance always is for D = 0: give the distance u keeps from v (D > 0)")
        tolerance = data.get("tolerance")
        if tolerance is not None:
            tolerance = float(tolerance)
            if kind == "orientation" and tolerance > 180:
                raise self.error(path + ("tolerance",), f"an orientation tolerance is in degrees, from 0 to 180, "
                                 f"not {tolerance:g}")
        return Template(
            edge=edge, index=index, kind=kind, name=data.get("name", f"{kind}{index}"), path=path,
            D=D, D_expr=D_expr, lam=float(data.get("lambda", 1.0)),
            d=self.expression(path + ("d",)) if "d" in data else None,
            s=self.expression(path + ("s",)) if "s" in data else None,
            when=self.cond(path + ("when",)), weight=float(data.get("weight", 1.0)),
            auxiliary=bool(data.get("auxiliary", False)), parent=data.get("parent"), anchor=data.get("anchor"),
            free=bool(data.get("free", False)), top=data.get("top"), tolerance=tolerance, at_least=at_least,
            between=bool(data.get("between keyframes", False)), source=dict(data),
        )

    def names(self, path) -> frozenset[str] | None:
        names = _get(self.data, path, None)
        if names is None:
            return None
        for i, name in enumerate(names):
            self.check_edge_name(name, path + (i,), interaction=True)
        return frozenset(names)

    def description_rules(self, edges: dict[str, EdgeCategory]) -> tuple[DescriptionRule, ...]:
        """The spec's ``descriptions`` (see :mod:`dsl.descriptions`), checked, with the defaults that apply."""
        attaching = {e.name: {t.anchor for t in e.templates if t.kind == "attachment"} for e in edges.values()}
        attaching = {name: anchors for name, anchors in attaching.items() if anchors}
        anchors = set().union(*attaching.values())
        # the anchors a message names: the four every venue speaks of, and the floor's where this one uses them
        named = [*ANCHORS, *(a for a in OWN_ANCHORS if a in anchors)]
        statuses = [e.name for e in edges.values() if e.is_self]
        defaults = {rule.name for rule in defaults_for(anchors)}
        own, off = [], []
        for i, data in enumerate(self.data.get("descriptions", [])):
            path = ("descriptions", i)
            name = data["name"]
            if data.get("off"):
                if name not in defaults:
                    raise self.error(path + ("name",), f"'off' switches off a default rule, and there is none "
                                     f"named {name!r}; {did_you_mean(name, defaults)}")
                off.append(name)
                continue
            if "links" not in data:
                raise self.error(path, "a description rule names the 'links' it counts: attachment anchors "
                                 f"({', '.join(named)}) or edge categories with an attachment template")
            for j, link in enumerate(data["links"]):
                if link in ANCHORS or link in OWN_ANCHORS:
                    if link not in anchors:
                        raise self.error(path + ("links", j), f"no attachment template of this spec has the anchor "
                                         f"{link!r}; its anchors: {', '.join(sorted(anchors)) or 'none'}")
                elif link not in attaching:
                    raise self.error(path + ("links", j), f"{link!r} is neither an anchor ({', '.join(named)}) "
                                     "nor an edge category with an attachment template; "
                                     f"{did_you_mean(link, [*named, *attaching])}")
            when = data.get("when")
            if when is not None and when not in statuses:
                raise self.error(path + ("when",), f"'when' names a status, and {when!r} is none; "
                                 f"{did_you_mean(when, statuses)}")
            least, most = data.get("at least", 0), data.get("at most")
            if most is not None and least > most:
                raise self.error(path + ("at most",), f"'at most' ({most}) is below 'at least' ({least})")
            if "at least" not in data and most is None:
                raise self.error(path, "a description rule gives 'at least', 'at most' or both")
            exempt = data.get("except", [])
            for j, label in enumerate(exempt):
                if label not in labels_of(self.categories):
                    raise self.error(path + ("except", j), f"unknown category or role {label!r}; "
                                     f"{did_you_mean(label, labels_of(self.categories))}")
            needs = data.get("with", [])
            for j, label in enumerate(needs):
                if label not in labels_of(self.categories):
                    raise self.error(path + ("with", j), f"unknown category or role {label!r}; "
                                     f"{did_you_mean(label, labels_of(self.categories))}")
            own.append(DescriptionRule(name, frozenset(data["links"]), data.get("role", "child"), when, least, most,
                                       path, frozenset(exempt), frozenset(needs)))
        names = [rule.name for rule in own]
        for i, rule in enumerate(own):
            if rule.name in names[:i]:
                raise self.error(rule.path + ("name",), f"a second description rule named {rule.name!r}")
        # 'held, or on or in one thing' counts the floor links this spec has (a bag under the table is not in a hand)
        floor = frozenset(FLOOR_ANCHORS) & anchors
        return tuple(replace(rule, links=rule.links | floor) if rule.name == ONE_PLACE and not rule.path else rule
                     for rule in rules_for(own, off, statuses, anchors, attaching))

    # -- checking ---------------------------------------------------------------------------------------

    def check_reverse_names(self, edges: dict[str, EdgeCategory]):
        seen: dict[str, str] = {}
        for edge in edges.values():
            if edge.reverse is None:
                continue
            path = ("edges", edge.name, "reverse")
            if edge.reverse in edges:
                raise self.error(path, f"reverse name {edge.reverse!r} is already an edge category")
            if edge.reverse in seen:
                raise self.error(path, f"reverse name {edge.reverse!r} is also the reverse of {seen[edge.reverse]!r}"
                                 " (f_ia must be a bijection)")
            seen[edge.reverse] = edge.name

    def check_room(self, spec: Spec):
        if spec.center is not None:
            self.check_category_name(spec.center, ("room", "center"))
            if spec.categories[spec.center].kind != "furniture":
                raise self.error(("room", "center"), f"the centre {spec.center!r} must be furniture")

    def check_category_name(self, name, path):
        if name not in self.categories:
            raise self.error(path, f"unknown node category {name!r}; {did_you_mean(name, self.categories)}")

    def check_edge_name(self, name, path, *, interaction=False, node: ast.Node | None = None):
        if name not in self.edges:
            raise self.error(path, f"unknown edge category {name!r}; {did_you_mean(name, self.edges)}", node)
        if interaction and self.edges[name].is_self:
            raise self.error(path, f"{name!r} is a status (self) category; an interaction category is needed", node)

    def check_condition(self, cond: ast.Node | None, path):
        if cond is None:
            return
        for node in ast.walk(cond):
            if isinstance(node, ast.Is):
                if node.subject not in ("u", "v"):
                    raise self.error(path, f"conditions test 'u' or 'v', not {node.subject!r}", node)
                if node.label not in self.spec.labels:
                    raise self.error(path, f"unknown category, kind or role {node.label!r}; "
                                     f"{did_you_mean(node.label, self.spec.labels)}", node)
            elif isinstance(node, ast.EdgeTest):
                if node.when not in EDGE_TESTS:
                    raise self.error(path, f"unknown test {node.when!r}; {did_you_mean(node.when, EDGE_TESTS)}"
                                     " (had, has, will test an edge u -> v, or a status of u, in the previous, "
                                     "current, next keyframe)",
                                     node)
                self.check_edge_name(node.category, path, node=node)  # a status: u's own, in that keyframe
                if node.target != "v":
                    if node.target not in ("any", "others"):
                        raise self.error(path, f"{node.when}() takes an edge category and, optionally, 'any' "
                                         f"(an edge from u to any node) or 'others' (an edge from any node but u "
                                         f"to v), not {node.target!r}", node)
                    if self.edges[node.category].is_self:
                        raise self.error(path, f"{node.category!r} is a status (self) category: "
                                         f"{node.when}({node.category}) already tests u's own", node)

    def check_template(self, edge: EdgeCategory, template: Template):
        path = template.path
        self.check_condition(template.when, path + ("when",))
        pairs = self.pair_representatives(edge, template)
        if template.kind == "attachment":
            need = {"seat": "seat", "hand": "hand", "top": "tops", "lie": "lie"}.get(template.anchor)
            for u, v in pairs:
                parent, child = (u, v) if template.parent == "u" else (v, u)
                if not parent.has(need):
                    raise self.error(path + ("anchor",), f"{template.edge!r} may connect {u.name!r} -> {v.name!r}, "
                                     f"but the parent {parent.name!r} has no {template.anchor}; narrow the edge's "
                                     f"or the template's 'when', or give {parent.name!r} a {need}")
            if template.free and template.anchor != "top":
                raise self.error(path + ("free",), "'free' applies to anchor: top (the child slides on the surface)")
            if template.top is not None:
                self.check_named_top(template, pairs)
            if template.anchor in ("floor", "under", "lie"):
                # every pair, not one per group: the groups do not tell heights (and lengths) apart
                check = self.check_on_the_floor if template.anchor != "lie" else self.check_lying
                for u, v in self.spec.pairs(edge, template):
                    check(template, u, v, *((u, v) if template.parent == "u" else (v, u)))
            return
        if template.D_expr is not None:
            for u, v in pairs or [(None, None)]:
                self.type_of(template.D_expr, u, v, path + ("D",), static=True, want=SCALAR)
        key = "d" if template.kind == "position" else "s"
        for u, v in pairs:
            for expr in self.spec.bind(template, u, v):
                if expr is not None:
                    self.type_of(expr, u, v, path + (key,), want=SCALAR)

    def check_named_top(self, template: Template, pairs: list[tuple[Category, Category]]):
        """An attachment's ``top`` goes with ``anchor: top`` and names a top that every parent it may attach to
        has (one group of categories per top names: the pairs are told apart by them)."""
        path = template.path + ("top",)
        if template.anchor != "top":
            raise self.error(path, f"'top' names which of the parent's tops the child goes on: it goes with "
                             f"anchor: top, not anchor: {template.anchor}")
        parents = [u if template.parent == "u" else v for u, v in pairs]
        if not any(template.top in parent.tops for parent in parents):
            names = sorted({name for parent in parents for name in parent.tops})
            raise self.error(path, f"unknown top {template.top!r}: no parent this template may attach to has one; "
                             f"{did_you_mean(template.top, names) if names else 'they have no tops'}")
        for u, v in pairs:
            parent = u if template.parent == "u" else v
            if template.top not in parent.tops:
                raise self.error(path, f"{template.edge!r} may connect {u.name!r} -> {v.name!r}, but the parent "
                                 f"{parent.name!r} has no top {template.top!r} (its tops: {', '.join(parent.tops)}); "
                                 f"narrow the edge's or the template's 'when', or give {parent.name!r} a top "
                                 f"{template.top!r}")

    def check_on_the_floor(self, template: Template, u: Category, v: Category, parent: Category, child: Category):
        """An ``anchor: floor`` or ``anchor: under`` child is an item (furniture and characters stand on the floor
        anyway); an ``under`` parent is furniture with room under it for the child's height."""
        path = template.path + ("anchor",)
        if child.kind != "item":
            raise self.error(path, f"{template.edge!r} may connect {u.name!r} -> {v.name!r}, but the child "
                             f"{child.name!r} is not an item ({child.kind}): only an item is put on the floor by an "
                             "attachment (characters and furniture stand there anyway); narrow the edge's or the "
                             "template's 'when'")
        if template.anchor != "under":
            return
        if parent.kind != "furniture":
            raise self.error(path, f"{template.edge!r} may connect {u.name!r} -> {v.name!r}, but the parent "
                             f"{parent.name!r} is not furniture ({parent.kind}): an item goes under furniture; "
                             "narrow the edge's or the template's 'when'")
        if child.height > parent.clearance + 1e-9:
            raise self.error(path, f"{template.edge!r} may put {child.name!r} ({child.height:g} m tall) under "
                             f"{parent.name!r}, which has {parent.clearance:g} m of room under it (its clearance: "
                             "where its lowest band above the floor starts); narrow the 'when', or lower the "
                             "child's bands or raise the parent's")

    def check_lying(self, template: Template, u: Category, v: Category, parent: Category, child: Category):
        """The child of a ``lie`` link is a character, and its lying body fits its parent's place to lie: all of
        it on the parent's footprint (a bed long and wide enough for it) and clear of the parent's bands above
        the mattress (a headboard, a bed's side rails)."""
        path = template.path + ("anchor",)
        if child.kind != "character":
            raise self.error(path, f"{template.edge!r} may connect {u.name!r} -> {v.name!r}, but the child "
                             f"{child.name!r} is not a character ({child.kind}): only characters lie down; narrow "
                             "the edge's or the template's 'when'")
        lie, body = parent.lie, child.lying
        c, s = math.cos(lie.turn), math.sin(lie.turn)
        corners = tuple((lie.offset[0] + c * x - s * y, lie.offset[1] + s * x + c * y)
                        for x, y in body.footprint().polygon())
        outline = outline_points(parent.footprint)
        if not polygon_covers(outline, corners):
            head, feet = chord(outline, lie.offset, lie.head)
            left, right = chord(outline, lie.offset, (-lie.head[1], lie.head[0]))
            raise self.error(path, f"{template.edge!r} may lay {child.name!r} on {parent.name!r}, which is too small "
                             f"for its lying body ({body.length:g} m from head to foot, {body.width:g} m wide: "
                             f"{body.length / 2:g} m and {body.width / 2:g} m each way from its centre); from the "
                             f"place to lie the footprint reaches {head:.3g} m towards the head, {feet:.3g} m towards "
                             f"the feet and {min(left, right):.3g} m to the nearer side; make {parent.name!r} bigger, "
                             f"move its 'lie' point, or give {child.name!r} a smaller 'lying' body")
        low, high = lie.height, lie.height + body.depth
        for band in parent.bands:
            if min(band.high, high) - max(band.low, low) <= 1e-9:
                continue  # under the mattress, or above the body
            if polygons_meet(corners, outline_points(band.footprint)):
                raise self.error(path, f"{template.edge!r} may lay {child.name!r} on {parent.name!r} with its lying "
                                 f"body ({low:g} to {high:g} m up) inside the band {band.name!r} of {parent.name!r} "
                                 f"({band.low:g} to {band.high:g} m): move the 'lie' point clear of it, or give "
                                 f"{child.name!r} a smaller 'lying' body")

    # -- category pairs, grouped --------------------------------------------------------------------------
    # A template is checked for every category pair it may apply to, and a vocabulary of hundreds of categories
    # has ~10^5 pairs; but what the check reads of a category is little: the labels its conditions (and the
    # side and region rules that rewrite it) test, what it has (a head, sides, tops, ...), the names of its sides
    # and tops, and the value of a static attribute a divisor reads. Categories alike in all of that are
    # checked once, as their group's first member: the groups are met in the order of their first members, so
    # the first pair that fails is the one the plain double loop over the categories would fail at, with the
    # same names in its message.

    def pair_representatives(self, edge: EdgeCategory, template: Template) -> list[tuple[Category, Category]]:
        """The category pairs ``spec.pairs(edge, template)`` yields, one per pair of groups of categories that
        no check of this template tells apart (:meth:`category_groups`), in the order the plain loop meets them."""
        rules = [r for r in (*self.spec.side_rules, *self.spec.region_rules)
                 if r.edges is None or template.edge in r.edges]
        lens = _tested_labels(edge.when, template.when, *(r.when for r in rules))
        divisors = _divisor_attributes(template.d, template.s, template.D_expr)
        out = []
        for group_u in self.category_groups(lens, divisors["u"]):
            for group_v in self.category_groups(lens, divisors["v"]):
                u, v = group_u[0], group_v[0]
                if self.spec.may_connect(edge, u, v) and self.spec.condition(template.when, u, v) is not False:
                    out.append((u, v))
        return out

    def category_groups(self, lens: frozenset[str], divisors: frozenset = frozenset()) -> list[list[Category]]:
        """The categories in groups that a condition testing only the labels ``lens`` and a type check cannot
        tell apart (the same of: those labels, what they have, their side and top names, the static attributes
        ``divisors``, ``(name, label)``, a divisor reads), each group in spec order, ordered by its first member.
        """
        memo = self.__dict__.setdefault("_groups", {})
        key = (lens, divisors)
        if key not in memo:
            groups: dict[tuple, list[Category]] = {}
            for category in self.categories.values():
                groups.setdefault(_type_signature(category, lens, divisors), []).append(category)
            memo[key] = list(groups.values())
        return memo[key]

    def check_rules(self, spec: Spec):
        for rule in spec.side_rules:
            self.check_condition(rule.when, rule.path + ("when",))
            groups = [g[0] for g in self.category_groups(_tested_labels(rule.when))]  # sides: in the signature
            for u in groups:
                for v in groups:
                    if spec.condition(rule.when, u, v) is not False and rule.side not in v.sides:
                        raise self.error(rule.path + ("side",), f"the rule applies to {u.name!r} -> {v.name!r} but "
                                         f"{v.name!r} has no side {rule.side!r}; "
                                         f"{did_you_mean(rule.side, v.sides) if v.sides else 'it has no sides'}")
        for rule in spec.region_rules:
            self.check_condition(rule.when, rule.path + ("when",))
            groups = [g[0] for g in self.category_groups(_tested_labels(rule.when))]  # what it has: too
            for u in groups:
                for v in groups:
                    if spec.condition(rule.when, u, v) is not False and not v.has(
                            None if rule.point == "position" else rule.point):
                        raise self.error(rule.path + ("point",), f"the rule applies to {u.name!r} -> {v.name!r} but "
                                         f"{v.name!r} has no {rule.point}")
        for rule in spec.surface_rules:
            self.check_condition(rule.when, rule.path + ("when",))
            for i, label in enumerate(rule.on):
                holders = [c for c in spec.categories.values() if label in c.labels]
                if label == FLOOR:
                    if holders:
                        also = (f"the category {FLOOR!r}" if holders[0].name == FLOOR
                                else f"{holders[0].name!r} has the role {FLOOR!r}")
                        raise self.error(rule.path + ("on", i), f"'{FLOOR}' here is the room's floor, and {also} "
                                         "too: rename that category or role")
                    continue
                if not holders:
                    raise self.error(rule.path + ("on", i), f"unknown category or role {label!r}; "
                                     f"{did_you_mean(label, [*spec.labels, FLOOR])}")
                if not any(c.tops for c in holders):
                    raise self.error(rule.path + ("on", i), f"no {label!r} has a top surface")
            self.check_rule_tops(rule)
        for rule in spec.implicit:
            self.check_condition(rule.when, rule.path + ("when",))
            self.check_edge_name(rule.add, rule.path + ("add",), interaction=True)
            if rule.via is not None:
                self.check_edge_name(rule.via, rule.path + ("via",), interaction=True)
            edge = spec.edges[rule.add]
            groups = [g[0] for g in self.category_groups(_tested_labels(rule.when, edge.when))]
            for u in groups:
                for v in groups:
                    if spec.condition(rule.when, u, v) is not False and not spec.may_connect(edge, u, v):
                        raise self.error(rule.path + ("when",), f"the rule may add {rule.add!r} from {u.name!r} to "
                                         f"{v.name!r}, which {rule.add!r} does not allow (its when: "
                                         f"{ast.unparse(edge.when)}); narrow the rule's 'when'")

    def check_rule_tops(self, rule: SurfaceRule):
        """A surface rule's ``tops`` name tops of what its ``on`` names, and each of those has one of them."""
        if rule.tops is None:
            return
        holders = [c for c in self.categories.values() if c.tops and c.labels & set(rule.on)]
        names = list(dict.fromkeys(name for c in holders for name in c.tops))
        for j, name in enumerate(rule.tops):
            if name not in names:
                raise self.error(rule.path + ("tops", j), f"unknown top {name!r}: nothing the rule's 'on' names has "
                                 f"one; {did_you_mean(name, names)}")
        for holder in holders:
            if not set(rule.tops) & set(holder.tops):
                label = next(label for label in rule.on if label in holder.labels)
                raise self.error(rule.path + ("tops",), f"{holder.name!r} (named by {label!r} in 'on') has none of "
                                 f"the tops {', '.join(rule.tops)} (its tops: {', '.join(holder.tops)}); name its "
                                 "tops here, or leave it out of 'on'")

    def type_of(self, node: ast.Node, u: Category | None, v: Category | None, path, *, static=False,
                want: str | None = None) -> str:
        result = self._type(node, u, v, path, static)
        if want is not None and result != want:
            raise self.error(path, f"this expression gives a {result}, but a {want} is needed here", node)
        return result

    def _type(self, node, u, v, path, static) -> str:
        if isinstance(node, ast.Number):
            return SCALAR
        if isinstance(node, ast.Name):
            if node.name in CONSTANTS:
                return SCALAR
            if node.name in NAMES:
                return NAMES[node.name].type
            if node.name in ("u", "v"):
                raise self.error(path, f"{node.name!r} is an instance: use one of its attributes, such as "
                                 f"{node.name}.position", node)
            names = ["u", "v", *CONSTANTS, *NAMES]
            raise self.error(path, f"unknown name {node.name!r}; {did_you_mean(node.name, names)}", node)
        if isinstance(node, ast.Attr):
            if not (isinstance(node.target, ast.Name) and node.target.name in ("u", "v")):
                raise self.error(path, "attributes belong to the instances 'u' and 'v'", node)
            if node.name not in ATTRIBUTES:
                raise self.error(path, f"unknown attribute {node.name!r}; {did_you_mean(node.name, ATTRIBUTES)}",
                                 node)
            attribute = ATTRIBUTES[node.name]
            if static and not attribute.static:
                raise self.error(path, f"D must not depend on poses: {node.target.name}.{node.name} moves; "
                                 "use numbers, radius and height", node)
            if attribute.label == "no" and node.label is not None:
                raise self.error(path, f"{node.name!r} takes no argument", node)
            if attribute.label == "required" and node.label is None:
                raise self.error(path, f"{node.name!r} needs a name, as in {node.target.name}.{node.name}(front)", node)
            category = u if node.target.name == "u" else v
            if category is None:
                return attribute.type
            need = attribute.needs
            if not category.has(need):
                raise self.error(path, f"{node.target.name} may be a {category.name!r}, which has no {need}: "
                                 "narrow the template's 'when' or declare it", node)
            if node.label is not None and attribute.label != "no":  # a named side or surface: its names
                names = getattr(category, need)
                if node.label not in names:
                    raise self.error(path, f"{category.name!r} has no {attribute.label_noun} {node.label!r}; "
                                     f"{did_you_mean(node.label, names)}", node)
            return attribute.type
        if isinstance(node, ast.Call):
            if node.function not in FUNCTIONS:
                raise self.error(path, f"unknown function {node.function!r}; {did_you_mean(node.function, FUNCTIONS)}",
                                 node)
            arg_types = tuple(self._type(a, u, v, path, static) for a in node.args)
            result = match_call(node.function, arg_types)
            if result is None:
                raise self.error(path, f"{node.function}({', '.join(arg_types)}) does not fit; "
                                 f"use {describe_signatures(node.function)}", node)
            return result
        if isinstance(node, ast.Neg):
            operand = self._type(node.operand, u, v, path, static)
            result = NEGATION.result(operand)
            if result is None:
                raise self.error(path, f"cannot negate a {operand}", node)
            return result
        if isinstance(node, ast.BinOp):
            left = self._type(node.left, u, v, path, static)
            right = self._type(node.right, u, v, path, static)
            result = OPERATORS[node.op].result(left, right)
            if result is None:
                raise self.error(path, f"cannot compute {left} {node.op} {right}", node)
            if node.op == "/" and _constant(node.right, u, v) == 0:
                pair = f" for {u.name!r} -> {v.name!r}" if u is not None and v is not None else ""
                always = "" if isinstance(node.right, ast.Number) else f": {ast.unparse(node.right)} is always 0"
                raise self.error(path, f"division by zero{pair}{always}", node.right)
            return result
        raise self.error(path, f"a condition is not allowed here: {ast.unparse(node)}", node)


def _floor_extent(category: Category) -> float:
    """How far a furniture's (or character's) footprint and bands reach from its position."""
    return max([category.footprint.bounding_radius()] + [b.footprint.bounding_radius() for b in category.bands])


def _tested_labels(*conditions: ast.Node | None) -> frozenset[str]:
    """The labels the ``is`` tests of these conditions name: all of a category a condition can see (its edge
    tests are unknown without keyframes, the same for every category)."""
    return frozenset(node.label for cond in conditions if cond is not None
                     for node in ast.walk(cond) if isinstance(node, ast.Is))


def _divisor_attributes(*expressions: ast.Node | None) -> dict[str, frozenset]:
    """Per instance (``u``, ``v``), the ``(name, label)`` of the static attributes read on the right of a ``/``
    in these expressions: their values decide the type check's division by zero."""
    out: dict[str, set] = {"u": set(), "v": set()}
    for expression in expressions:
        if expression is None:
            continue
        for node in ast.walk(expression):
            if isinstance(node, ast.BinOp) and node.op == "/":
                for inner in ast.walk(node.right):
                    if (isinstance(inner, ast.Attr) and isinstance(inner.target, ast.Name)
                            and inner.target.name in out and inner.name in ATTRIBUTES
                            and ATTRIBUTES[inner.name].static):
                        out[inner.target.name].add((inner.name, inner.label))
    return {name: frozenset(found) for name, found in out.items()}


_NEEDS = tuple(sorted({a.needs for a in ATTRIBUTES.values() if a.needs} | {"seat", "hand", "head", "tops", "sides"}))
_NAMED = tuple(sorted({a.needs for a in ATTRIBUTES.values() if a.needs and a.label != "no"}))


def _type_signature(category: Category, lens: frozenset[str], divisors: frozenset) -> tuple:
    """All that a condition testing the labels ``lens`` and the type check of an expression read of a category
    (see :meth:`_Checker.category_groups`)."""
    values = []
    for name, label in sorted(divisors, key=repr):
        attribute = ATTRIBUTES[name]
        usable = category.has(attribute.needs) and (label is None or label in (getattr(category, attribute.needs)
                                                                               if attribute.needs else ()))
        values.append(attribute.of(category, label) if usable else None)
    return (category.labels & lens, tuple(category.has(need) for need in _NEEDS),
            tuple(frozenset(getattr(category, need) or ()) for need in _NAMED), tuple(values))


def _constant(node: ast.Node, u: Category | None, v: Category | None) -> float | None:
    """The value of an expression that does not depend on poses (numbers, pi, radius, height), else None."""
    if isinstance(node, ast.Number):
        return node.value
    if isinstance(node, ast.Name):
        return CONSTANTS.get(node.name)
    if isinstance(node, ast.Attr) and isinstance(node.target, ast.Name) and node.name in ATTRIBUTES:
        attribute = ATTRIBUTES[node.name]
        if not attribute.static:
            return None
        category = u if node.target.name == "u" else v
        return None if category is None else attribute.of(category, node.label)
    if isinstance(node, ast.Neg):
        value = _constant(node.operand, u, v)
        return None if value is None else NEGATION.scalar(value)
    if isinstance(node, ast.BinOp):
        left, right = _constant(node.left, u, v), _constant(node.right, u, v)
        if left is None or right is None:
            return None
        return OPERATORS[node.op].scalar(left, right)  # the scalar forms: inf or nan, never an exception
    return None


def _get(data, path, default=KeyError):
    for part in path:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            if default is KeyError:
                raise
            return default
    return data


_ = (POINT, SHAPE, VECTOR)  # re-exported names used by the compiler's type switch
