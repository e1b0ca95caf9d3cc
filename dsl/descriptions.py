"""The rules a keyframe description must obey: a sitter has a seat, two hands at most, held or put down.

A description rule counts a node's *attachment links* (section 6.1.3): the links of the spec's attachment
templates whose conditions hold in the keyframe, each with its ``anchor`` (``seat``, ``hand``, ``top``,
``position``) and its edge category. A rule names which links it counts (anchors or edge categories), the
node's role in them (the ``child`` that is attached, or the ``parent`` it is attached to), optionally a
status the node must have for the rule to apply, and the bounds: ``at least`` and ``at most``. Counting by
anchor keeps the rules the same in every venue, whatever its edges are called: the restaurant's and the
barber shop's ``sit on`` are both ``seat`` links.

Every spec has the :data:`DEFAULT_RULES` wherever the statuses and anchors they name exist in it; its own
``descriptions:`` add more, replace a default of the same name, or switch one off (``off: true``). The
rules are checked by the constraint compiler (so ``snippet compile --keyframes``, ``snippet instantiate``
and every sample ``snippet run`` or a session draws, which is drawn again when it breaks one), by the
generator's validity metric, and by ``snippet check``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from snippet.model import KeyframeDescription

ANCHORS = ("seat", "hand", "top", "position")  # what an attachment template's anchor may be
ROLES = ("child", "parent")


@dataclass(frozen=True)
class Link:
    """One attachment in a keyframe: ``child`` follows ``parent`` at the parent's ``anchor``, through ``edge``; for
    ``anchor: top``, on the parent's ``top`` of that name (None: on whichever of its tops, see :func:`top_meant`)."""

    child: str
    parent: str
    edge: str
    anchor: str
    top: str | None = None


def top_meant(template, parent) -> str | None:
    """Which top of ``parent`` (a category) an attachment ``template`` with ``anchor: top`` puts its child on: the
    template's own ``top``; else the parent's first declared top, unless the child is ``free`` on a parent with
    several (the reception desk's upper and lower tops), where the solver picks one: None. None for any other
    anchor.

    >>> from dsl.spec import load_spec
    >>> reception, restaurant = load_spec("specs/reception.yaml"), load_spec("specs/restaurant.yaml")
    >>> top_meant(reception.edges["above"].templates[0], reception.categories["desk"])     # upper or lower
    >>> top_meant(restaurant.edges["above"].templates[0], restaurant.categories["table"])
    'top'
    """
    if template.anchor != "top":
        return None
    if template.top is not None:
        return template.top
    if not parent.tops or (template.free and len(parent.tops) > 1):
        return None
    return next(iter(parent.tops))


@dataclass(frozen=True)
class DescriptionRule:
    """A node with ``when`` among its statuses (every node when ``when`` is None) is the ``role`` of links,
    whose anchor or edge category is one of ``links``, to at least ``least`` and at most ``most`` others."""

    name: str
    links: frozenset[str]
    role: str = "child"
    when: str | None = None
    least: int = 0
    most: int | None = None
    path: tuple = ()  # where the spec declares it (empty for a default rule)
    exempt: frozenset[str] = frozenset()  # categories or roles of partners that are not counted (menus stack)
    needs: frozenset[str] = frozenset()  # the rule applies only to a node with a partner of these (a pot with soup)
    per_seat: bool = False  # ``most`` is per seat of the node's category (its ``seats``; one where it has a seat)

    def counts(self, link: Link) -> bool:
        return link.anchor in self.links or link.edge in self.links

    def describe(self) -> str:
        """What the rule asks, in words.

        >>> for rule in DEFAULT_RULES[:2] + DEFAULT_RULES[4:5]:
        ...     print(rule.describe())
        a 'sitting' node is the child of >= 1 seat link
        a 'standing' node is the child of no seat link
        every node is the parent of <= 2 hand links
        """
        who = f"a {self.when!r} node" if self.when else "every node"
        if self.needs:
            who += f" linked to a {'/'.join(sorted(self.needs))}"
        if self.most is None:
            bounds, n = f">= {self.least}", self.least
        elif self.least == self.most:
            bounds, n = (f"exactly {self.least}" if self.least else "no"), self.least or 1
        else:
            bounds, n = (f"{self.least} to {self.most}" if self.least else f"<= {self.most}"), self.most
        each = " per seat it has" if self.per_seat else ""
        return f"{who} is the {self.role} of {bounds} {'/'.join(sorted(self.links))} link{'s' * (n != 1)}{each}"

    def bound(self, category) -> int | None:
        """``most`` for a node of ``category``: per seat for a ``per_seat`` rule (a sofa for three takes three)."""
        if self.most is None or not self.per_seat or category is None:
            return self.most
        return self.most * max(len(category.seats), 1)


# Universal rules of plausible descriptions; a spec gets each one where the status and anchors it names exist.
DEFAULT_RULES: tuple[DescriptionRule, ...] = (
    DescriptionRule("sitting needs a seat", frozenset({"seat"}), "child", when="sitting", least=1),
    DescriptionRule("standing is not seated", frozenset({"seat"}), "child", when="standing", most=0),
    DescriptionRule("walking is not seated", frozenset({"seat"}), "child", when="walking", most=0),
    DescriptionRule("one seat at a time", frozenset({"seat"}), "child", most=1),
    DescriptionRule("at most two items in hand", frozenset({"hand"}), "parent", most=2),
    DescriptionRule("held, or on or in one thing", frozenset({"hand", "top", "position"}), "child", most=1),
    DescriptionRule("a sitter per seat", frozenset({"seat"}), "parent", most=1, per_seat=True),
)

# Lying down (a `lie` link lays a character on a bed): defaults of a spec whose attachments lie, and only there.
LYING_RULES: tuple[DescriptionRule, ...] = (
    DescriptionRule("lying needs a bed", frozenset({"lie"}), "child", when="lying", least=1),
    DescriptionRule("standing is not lying", frozenset({"lie"}), "child", when="standing", most=0),
    DescriptionRule("walking is not lying", frozenset({"lie"}), "child", when="walking", most=0),
    DescriptionRule("sitting is not lying", frozenset({"lie"}), "child", when="sitting", most=0),
    DescriptionRule("lying is not seated", frozenset({"seat"}), "child", when="lying", most=0),
    DescriptionRule("one bed at a time", frozenset({"lie"}), "child", most=1),
)


@dataclass(frozen=True)
class Violation:
    """A rule broken by one node of one keyframe (``keyframe`` 0-based)."""

    rule: DescriptionRule
    keyframe: int
    node: str
    category: str
    count: int  # how many others the node is linked to (the bounds are on this)
    partners: tuple[str, ...]  # those others
    edges: tuple[str, ...] = ()  # the spec's edge categories whose links the rule counts
    top: str | None = None  # a top's capacity (rule.most) or headroom is exceeded: the top's name, the partners on it
    detail: str | None = None  # what the node has, in words, where the rule is a top's headroom
    most: int | None = None  # the rule's upper bound for this node, where it differs (per seat)

    def _what(self) -> tuple[str, str]:
        """``("is sitting but the child of no 'sit on' link", "at least 1")``: what the node has, and the bound."""
        kinds = " or ".join(repr(e) for e in self.edges) or "/".join(sorted(self.rule.links))
        if self.count == 0:
            has = f"the {self.rule.role} of no {kinds} link"
        else:
            has = (f"the {self.rule.role} of {self.count} {kinds} link{'s' * (self.count != 1)} "
                   f"({', '.join(self.partners)})")
        most = self.rule.most if self.most is None else self.most
        bound = f"at least {self.rule.least}" if self.count < self.rule.least else f"at most {most}"
        return f"{f'is {self.rule.when} but ' if self.rule.when else 'is '}{has}", bound

    @property
    def reason(self) -> str:
        """``is sitting but the child of no 'sit on' link (at least 1)``; for a top's capacity, ``has 4 items on its
        top 'top' (g1, g2, g3, g4), more than its capacity of 3``."""
        if self.detail is not None:
            return self.detail
        if self.top is not None:
            return over_capacity(self.top, self.partners, self.rule.most)
        what, bound = self._what()
        return f"{what} ({bound})"

    @property
    def message(self) -> str:
        """``'customer-7' (customer) is sitting but the child of no 'sit on' link (at least 1; rule 'sitting needs
        a seat')``; ``'tray-1' (tray) has 4 items on its top 'top' (...), more than its capacity of 3``."""
        if self.top is not None:
            return f"{self.node!r} ({self.category}) {self.reason}"
        what, bound = self._what()
        return f"{self.node!r} ({self.category}) {what} ({bound}; rule {self.rule.name!r})"


def over_capacity(top: str, children: Sequence[str], capacity: int) -> str:
    """What a top holding more than its capacity has, in words (the compiler's and ``snippet check``'s).

    >>> over_capacity("top", ["glass-1", "glass-2"], 1)
    "has 2 items on its top 'top' (glass-1, glass-2), more than its capacity of 1"
    """
    return f"has {len(children)} items on its top {top!r} ({', '.join(children)}), more than its capacity of {capacity}"


def too_tall(top: str, child: str, height: float, headroom: float) -> str:
    """What a top holding an item taller than its headroom has, in words (the compiler's and ``snippet check``'s).

    >>> too_tall("shelf", "bottle-1", 0.32, 0.25)
    "has bottle-1 (0.32 m tall) on its top 'shelf', which has 0.25 m of headroom"
    """
    return f"has {child} ({height:g} m tall) on its top {top!r}, which has {headroom:g} m of headroom"


def edge_facts(frames: Sequence[KeyframeDescription], k: int, u: str, v: str):
    """The had/has/will tests of a spec condition for u -> v in keyframe k (the constraint compiler's too): an
    interaction on u -> v, a status of u (statuses go on self edges only, interactions never do), with
    ``anyone`` an interaction from u to any node, with ``others`` one from any node but u to v; false before the
    first keyframe and after the last."""
    def facts(when: str, category: str, anyone: bool = False, others: bool = False) -> bool:
        j = {"had": k - 1, "has": k, "will": k + 1}[when]
        if not 0 <= j < len(frames):
            return False
        if anyone:
            return frames[j].has_from(u, category)
        if others:
            return frames[j].has_to(v, category, besides=u)
        return frames[j].has(u, v, category) or frames[j].has(u, u, category)
    return facts


def attachments(spec, frames: Sequence[KeyframeDescription], k: int) -> list[Link]:
    """Every attachment link of keyframe k: the spec's attachment templates (``sit on``, ``hold``, ``above``,
    ``inside``, ...) whose conditions hold. Edges with unknown categories, and edges the spec does not allow,
    attach nothing.

    >>> from dsl.spec import load_spec
    >>> from snippet.model import KeyframeDescription as G
    >>> g = G.build([("c", "chef"), ("d", "dish"), ("s", "soup")], [("c", "d", "hold"), ("s", "d", "inside")])
    >>> [(a.child, a.parent, a.edge, a.anchor) for a in attachments(load_spec("specs/kitchen.yaml"), [g], 0)]
    [('d', 'c', 'hold', 'hand'), ('s', 'd', 'inside', 'position')]
    """
    frame = frames[k]
    out = []
    for u, v, category in frame.interactions():
        edge = spec.edges.get(category)
        cu, cv = spec.categories.get(frame.node(u).category), spec.categories.get(frame.node(v).category)
        if edge is None or edge.is_self or cu is None or cv is None:
            continue
        facts = edge_facts(frames, k, u, v)
        if spec.condition(edge.when, cu, cv, facts) is False:
            continue
        for template in edge.templates:
            if template.kind == "attachment" and spec.condition(template.when, cu, cv, facts):
                child, parent = (v, u) if template.parent == "u" else (u, v)
                out.append(Link(child, parent, category, template.anchor,
                                top_meant(template, cu if template.parent == "u" else cv)))
    return out


def violations(spec, frame: KeyframeDescription, links: Iterable[Link], k: int = 0) -> list[Violation]:
    """The description rules of ``spec`` that the nodes of ``frame`` break, given the frame's attachment
    ``links`` (:func:`attachments`, or the compiler's own); in node order, then rule order.

    >>> from dsl.spec import load_spec
    >>> from snippet.model import KeyframeDescription as G
    >>> restaurant = load_spec("specs/restaurant.yaml")
    >>> g = G.build([("c", "customer"), ("t", "table")], [("c", "c", "sitting"), ("c", "t", "look at")])
    >>> for v in violations(restaurant, g, attachments(restaurant, [g], 0)):
    ...     print(v.message)
    'c' (customer) is sitting but the child of no 'sit on' link (at least 1; rule 'sitting needs a seat')
    """
    links = list(links)
    out = []
    for node in frame.nodes:
        statuses = frame.statuses(node.id)
        for rule in spec.description_rules:
            if rule.when is not None and rule.when not in statuses:
                continue
            # the other ends, each once: two links to one parent (held and also touching it) are one attachment
            partners = tuple(dict.fromkeys(link.parent if rule.role == "child" else link.child for link in links
                                           if rule.counts(link) and getattr(link, rule.role) == node.id))
            if rule.needs and not any(rule.needs & _labels(spec, frame, p) for p in partners):
                continue
            if rule.exempt:
                partners = tuple(p for p in partners if not rule.exempt & _labels(spec, frame, p))
            most = rule.bound(spec.categories.get(node.category))
            if len(partners) < rule.least or (most is not None and len(partners) > most):
                edges = tuple(sorted(e.name for e in spec.edges.values() if e.name in rule.links or any(
                    t.kind == "attachment" and t.anchor in rule.links for t in e.templates)))
                out.append(Violation(rule, k, node.id, node.category, len(partners), partners, edges,
                                     most=most if most != rule.most else None))
        out.extend(_over_capacity(spec, node, links, k))
        out.extend(_too_tall(spec, frame, node, links, k))
        out.extend(_overfull(spec, frame, node, links, k))
    return out


CAPACITY = "capacity"  # the name of the rule a top's capacity is (a Violation's rule, in messages)
HEADROOM = "headroom"  # the name of the rule a top's headroom is
ROOM_ON_TOP = "room on the top"  # the rule that what is linked onto a top fits on it without overlapping


def _over_capacity(spec, node, links: list[Link], k: int) -> list[Violation]:
    """A node whose top has a ``capacity`` and more children linked onto it (``anchor: top`` links that mean that
    top, each child once): one violation per such top. A free child on a parent with several tops is on none of
    them here (the solver keeps it within the capacities, ``snippet check`` counts where it lies)."""
    category = spec.categories.get(node.category)
    out = []
    for name, top in (category.tops.items() if category is not None else ()):
        if top.capacity is None:
            continue
        children = tuple(dict.fromkeys(link.child for link in links
                                       if link.parent == node.id and link.anchor == "top" and link.top == name))
        if len(children) > top.capacity:
            rule = DescriptionRule(CAPACITY, frozenset({"top"}), "parent", most=top.capacity)
            edges = tuple(sorted({link.edge for link in links if link.parent == node.id and link.child in children}))
            out.append(Violation(rule, k, node.id, node.category, len(children), children, edges, top=name))
    return out


def _too_tall(spec, frame: KeyframeDescription, node, links: list[Link], k: int) -> list[Violation]:
    """A node whose top has a ``headroom`` and a child linked onto it (``anchor: top`` links that mean that top)
    taller than that (a bottle too tall for the shelf it is put on): one violation per such child."""
    category = spec.categories.get(node.category)
    out = []
    for name, top in (category.tops.items() if category is not None else ()):
        if top.headroom is None:
            continue
        for link in links:
            if link.parent != node.id or link.anchor != "top" or link.top != name:
                continue
            child = spec.categories.get(frame.node(link.child).category)
            if child is not None and child.height > top.headroom + 1e-9:
                rule = DescriptionRule(HEADROOM, frozenset({"top"}), "parent")
                out.append(Violation(rule, k, node.id, node.category, 1, (link.child,), (link.edge,), top=name,
                                     detail=too_tall(name, link.child, child.height, top.headroom)))
    return out


def overfull(top: str, children: Sequence[str], covered: float, area: float) -> str:
    """What a top with more linked onto it than its area holds has, in words.

    >>> overfull("top", ["b1", "b2"], 0.0816, 0.06)  # doctest: +ELLIPSIS
    "has 2 items on its top 'top' (b1, b2) whose footprints cover 0.082 m², more than the top's 0.060 m²: they ..."
    """
    shown = ", ".join(children) if len(children) <= 8 else f"{', '.join(children[:6])}, … {len(children) - 6} more"
    return (f"has {len(children)} items on its top {top!r} ({shown}) whose footprints cover "
            f"{covered:.3f} m², more than the top's {area:.3f} m²: they cannot lie on it without overlapping")


def _overfull(spec, frame: KeyframeDescription, node, links: list[Link], k: int) -> list[Violation]:
    """A top (one that does not ``share``) whose linked children's footprints (``anchor: top`` links that mean
    it) cover more than its own footprint's area: no placement puts them all on it apart, so the description
    asks the impossible. A necessary condition only: items whose areas fit may still not pack."""
    category = spec.categories.get(node.category)
    out = []
    for name, top in (category.tops.items() if category is not None else ()):
        if top.shares:
            continue
        children = tuple(dict.fromkeys(link.child for link in links
                                       if link.parent == node.id and link.anchor == "top" and link.top == name))
        kinds = [spec.categories.get(frame.node(child).category) for child in children]
        if len(children) < 2 or any(kind is None for kind in kinds):
            continue
        covered, area = sum(kind.footprint.area for kind in kinds), top.footprint.area
        if covered > area + 1e-9:
            rule = DescriptionRule(ROOM_ON_TOP, frozenset({"top"}), "parent")
            edges = tuple(sorted({link.edge for link in links if link.parent == node.id and link.child in children}))
            out.append(Violation(rule, k, node.id, node.category, len(children), children, edges, top=name,
                                 detail=overfull(name, children, covered, area)))
    return out


def _labels(spec, frame: KeyframeDescription, node_id: str) -> frozenset[str]:
    category = spec.categories.get(frame.node(node_id).category)
    return category.labels if category is not None else frozenset()


def rules_for(spec_rules: Sequence[DescriptionRule], off: Iterable[str], statuses: Iterable[str],
              anchors: Iterable[str], edges: Iterable[str]) -> tuple[DescriptionRule, ...]:
    """A spec's rules: the defaults that apply to it (their status is one of its ``statuses`` and one of the
    links they count is among its attachment ``anchors`` or ``edges``), less those switched ``off`` or
    replaced by one of the spec's own of the same name, then the spec's own.

    >>> [r.name for r in rules_for([], ["one seat at a time"], ["standing"], ["hand", "top"], ["hold"])]
    ['at most two items in hand', 'held, or on or in one thing']
    """
    own = {rule.name for rule in spec_rules}
    off, statuses, known = set(off), set(statuses), set(anchors) | set(edges)
    defaults = tuple(rule for rule in defaults_for(anchors)
                     if rule.name not in own and rule.name not in off
                     and (rule.when is None or rule.when in statuses) and rule.links & known)
    return defaults + tuple(spec_rules)


def defaults_for(anchors: Iterable[str]) -> tuple[DescriptionRule, ...]:
    """The default rules a spec with attachments of these ``anchors`` may have: :data:`DEFAULT_RULES`, and
    :data:`LYING_RULES` where one of them lays a character on a bed (``lie``)."""
    return DEFAULT_RULES + (LYING_RULES if "lie" in set(anchors) else ())
