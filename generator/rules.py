"""The venue spec's description rules as masks on the generator's decisions, in training and in sampling.

A model trained with rules (``snippet train``, the default where the dataset's venue has a shipped spec) gives
probability zero to what its venue's spec forbids, and is trained that way: the teacher-forced likelihood is
normalised over the same allowed decisions the sampler draws from (:mod:`generator.encoding`,
:mod:`generator.sampling`). So the rules are part of the model — read from the spec, not mined from the data —
and hold whether sampling is restricted to the training support or not (``restrict=False``).

What the spec says, compiled into plain data (:class:`SpecRules`, stored in the checkpoint: a model samples
without its spec file):

- which (source category, target category, edge category) the spec allows at all (an edge's ``when``, a
  status's ``when`` for its node; conditions on other edges count as allowed): the add-edges module's
  candidates, the supported ones and those inside OTHER, are only those;
- attachments (``hold``, ``above``, ``inside``, ``sit on``, ...: the spec's attachment templates) give a child
  one parent: no candidate attaches a child that already has another parent (an onion is not in a hand and in
  a pot, a dish not held by two chefs);
- the description rules' upper bounds (:mod:`dsl.descriptions`: at most two items in hand, one food in a
  container, a sitter per seat, ...): no candidate takes a node past one;
- the lower bounds (a sitting node has a seat) and causality (section 8: an item that enters after the first
  keyframe is carried by a character or at a source that ``produces`` it): the add-edges module may not STOP
  while a node falls short of one and a remaining allowed candidate would mend it, and an item that entered
  without a cause yet is attached only where that gives it one (an onion does not enter inside a pot); the
  add-nodes module adds an item only where it can have one (:func:`entry_barred`: a source of it, or a free
  hand that may hold it);
- a lower bound that holds with a status is kept through the whole transition: the add-edges module adds no
  ``sitting`` to a node that has no seat while no open candidate would give it one (every seat taken), and the
  delete-edges module may not STOP while a node that lost its seat (its link deleted, or its seat in the
  delete-nodes module) still has ``sitting`` (:class:`DeleteState`); no training transition moves a seated
  sitter to another seat;
- the node categories of the venue's spec (:func:`foreign_barred`): a model of several venues adds no node of
  another venue's category (a bun in the barber shop), in any keyframe.

A decision of the training data that a rule forbids is scored as if the rule allowed it (the real data's few
re-identified onions, see :data:`generator.data.overcooked`), so every test sequence keeps a finite NLL;
:attr:`RuleState.exempted` counts them.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from dsl.spec import load_spec
from snippet.errors import UserError
from snippet.resources import shipped_spec


@dataclass(frozen=True)
class Bound:
    """One description rule as counts: a node of a category in ``categories`` (with status ``when``) is the
    ``role`` of at least ``least`` and at most ``most[category]`` links counted by ``links`` (anchors or edge
    categories); partners of ``exempt`` categories are not counted; with ``needs`` the rule applies only to a
    node with a partner of one of those categories."""

    name: str
    links: frozenset[str]
    role: str
    when: str | None
    least: int
    most: dict[str, int | None]  # per node category
    exempt: frozenset[str] = frozenset()
    needs: frozenset[str] = frozenset()

    def counts(self, anchor: str, edge: str) -> bool:
        return anchor in self.links or edge in self.links


@dataclass(frozen=True)
class SpecRules:
    """One venue's rules (see the module docstring), in the categories of the model's vocabulary."""

    venue: str
    allowed: frozenset[tuple[str, str, str]]
    attaching: dict[tuple[str, str, str], tuple[tuple[str, str], ...]]  # triple -> ((child end "u"/"v", anchor),)
    characters: frozenset[str]
    movable: frozenset[str]
    produces: dict[str, frozenset[str]]
    bounds: tuple[Bound, ...] = ()
    # an item enters only where an edge the model can choose (the training support) would give it its cause;
    # False in checkpoints written before the field, trained without it (where any source or free hand will do)
    entry_supported: bool = True
    # a hand stays free for an item that entered and has no cause yet (False in checkpoints before the field)
    reserve_hands: bool = True
    # the node categories of the venue's spec: the add-nodes module adds no other (a bun in the barber shop);
    # None in checkpoints written before the field, trained without that mask
    known: frozenset[str] | None = None
    # a free hand counts for an item's entry only where a candidate edge would put the item in it (a customer may
    # hold a plate, but the model only looks at one: no plate enters at a table of customers); False before
    entry_held: bool = True
    # a lower bound that holds with a status (sitting needs a seat) is kept through the transition: the status is
    # not added where no open candidate gives the node its link, and the delete-edges module does not stop while
    # a node it could mend falls short (False in checkpoints before the field)
    lower_bounds: bool = True
    _allowed_by_pair: dict = field(default=None, init=False, repr=False, compare=False)
    _pair_counts: dict = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        by_pair: dict[tuple[str, str], set[str]] = {}
        for u, v, c in self.allowed:
            by_pair.setdefault((u, v), set()).add(c)
        object.__setattr__(self, "_allowed_by_pair", by_pair)
        object.__setattr__(self, "_pair_counts", {})

    @classmethod
    def from_spec(cls, spec, vocabulary) -> SpecRules:
        """Compile ``spec``'s rules over ``vocabulary``'s categories (categories the spec lacks allow nothing)."""
        categories = [c for c in vocabulary.node_categories if c in spec.categories]
        allowed, attaching = set(), {}
        for cu in categories:
            u = spec.categories[cu]
            for c in vocabulary.statuses:
                edge = spec.edges.get(c)
                if edge is not None and edge.is_self and spec.condition(edge.when, u, u) is not False:
                    allowed.add((cu, cu, c))
            for cv in categories:
                v = spec.categories[cv]
                for c in vocabulary.interactions:
                    edge = spec.edges.get(c)
                    if edge is None or edge.is_self or spec.condition(edge.when, u, v) is False:
                        continue
                    allowed.add((cu, cv, c))
                    links = tuple(("v" if t.parent == "u" else "u", t.anchor) for t in edge.templates
                                  if t.kind == "attachment" and spec.condition(t.when, u, v) is not False)
                    if links:
                        attaching[(cu, cv, c)] = links
        bounds = []
        for rule in spec.description_rules:
            if rule.least == 0 and rule.most is None:
                continue

            def having(labels):
                return frozenset(c for c in categories if labels & spec.categories[c].labels)

            bounds.append(Bound(rule.name, frozenset(rule.links), rule.role, rule.when, rule.least,
                                {c: rule.bound(spec.categories[c]) for c in categories},
                                having(rule.exempt), having(rule.needs)))
        return cls(spec.venue, frozenset(allowed), attaching,
                   frozenset(c for c in categories if spec.categories[c].is_character),
                   frozenset(c for c in categories if "movable" in spec.categories[c].labels),
                   {c: frozenset(spec.categories[c].produces) for c in categories if spec.categories[c].produces},
                   tuple(bounds), known=frozenset(categories))

    # -- plain data for the checkpoint --------------------------------------------------------------------

    def to_dict(self) -> dict:
        return {"venue": self.venue, "allowed": sorted(list(t) for t in self.allowed),
                "attaching": sorted([list(t), [list(x) for x in links]] for t, links in self.attaching.items()),
                "characters": sorted(self.characters), "movable": sorted(self.movable),
                "produces": {c: sorted(p) for c, p in sorted(self.produces.items())},
                "bounds": [{"name": b.name, "links": sorted(b.links), "role": b.role, "when": b.when,
                            "least": b.least, "most": dict(sorted(b.most.items())), "exempt": sorted(b.exempt),
                            "needs": sorted(b.needs)} for b in self.bounds],
                "entry_supported": self.entry_supported, "reserve_hands": self.reserve_hands,
                **({} if self.known is None else {"known": sorted(self.known)}), "lower_bounds": self.lower_bounds,
                "entry_held": self.entry_held}

    @classmethod
    def from_dict(cls, data: Mapping) -> SpecRules:
        return cls(str(data["venue"]), frozenset(tuple(map(str, t)) for t in data["allowed"]),
                   {tuple(map(str, t)): tuple((str(e), str(a)) for e, a in links) for t, links in data["attaching"]},
                   frozenset(map(str, data["characters"])), frozenset(map(str, data["movable"])),
                   {str(c): frozenset(map(str, p)) for c, p in data["produces"].items()},
                   tuple(Bound(str(b["name"]), frozenset(b["links"]), str(b["role"]), b["when"], int(b["least"]),
                               {str(c): (None if m is None else int(m)) for c, m in b["most"].items()},
                               frozenset(b["exempt"]), frozenset(b["needs"])) for b in data["bounds"]),
                   bool(data.get("entry_supported", False)), bool(data.get("reserve_hands", False)),
                   None if data.get("known") is None else frozenset(map(str, data["known"])),
                   bool(data.get("entry_held", False)), bool(data.get("lower_bounds", False)))

    # -- counts -------------------------------------------------------------------------------------------

    def allowed_count(self, nodes: Mapping[str, str], statuses: Iterable[str], interactions: Iterable[str]) -> int:
        """How many (source, target, category) over ``nodes`` the spec allows (self pairs: statuses only)."""
        key = (frozenset(statuses), frozenset(interactions))
        per_pair = self._pair_counts.get(key)
        if per_pair is None:  # (statuses, interactions) allowed per category pair: the same for every graph
            statuses, interactions = key
            per_pair = self._pair_counts[key] = {pair: (len(edges & statuses), len(edges & interactions))
                                                 for pair, edges in self._allowed_by_pair.items()}
        count: dict[str, int] = {}
        for category in nodes.values():
            count[category] = count.get(category, 0) + 1
        total = 0
        for cu, n_u in count.items():
            for cv, n_v in count.items():
                n_statuses, n_interactions = per_pair.get((cu, cv), (0, 0))
                total += n_u * n_statuses + n_u * (n_u - 1) * n_interactions if cu == cv else n_u * n_v * n_interactions
        return total

    def hand_bound(self, category: str) -> int | None:
        """At most how many items a node of ``category`` holds (the description rules' hand bound), or None."""
        bounds = [b.most.get(category) for b in self.bounds if b.role == "parent" and "hand" in b.links
                  and b.when is None and b.most.get(category) is not None]
        return min(bounds) if bounds else None

    def hand_exempt(self) -> frozenset[str]:
        """The item categories the hand bounds do not count (menus stack in one hand): they take no hand."""
        bounds = [b.exempt for b in self.bounds if b.role == "parent" and "hand" in b.links and b.when is None]
        return frozenset.intersection(*bounds) if bounds else frozenset()

    def may_hold(self, character: str, item: str) -> bool:
        """Whether a ``character`` may attach an ``item`` to itself by some edge (a hold)."""
        return any(cu == character and cv == item and any(end == "v" for end, _ in links)
                   for (cu, cv, _), links in self.attaching.items())

    def links_of(self, nodes: Mapping[str, str], triple: tuple[str, str, str]) -> tuple[tuple[str, str, str], ...]:
        """The attachment links an edge makes: ``(child, parent, anchor)``."""
        u, v, c = triple
        return tuple((u, v, a) if end == "u" else (v, u, a)
                     for end, a in self.attaching.get((nodes[u], nodes[v], c), ()))


class RuleState:
    """One add-edges module's graph under the rules: which candidates are barred, whether STOP is.

    ``nodes`` and ``edges`` are the graph when the module starts (plain data, not changed here); ``arrived`` the
    nodes added in this transition that need a cause (none in the first keyframe, which sets the scene)."""

    def __init__(self, rules: SpecRules, nodes: Mapping[str, str], edges: Mapping[tuple[str, str], set[str]],
                 arrived: Iterable[str] = ()):
        self.rules = rules
        self.nodes = nodes
        self.edges: dict[tuple[str, str], set[str]] = {pair: set(c) for pair, c in edges.items()}
        self.parents: dict[str, set[str]] = {}
        self.links: list[tuple[str, str, str, str]] = []  # (child, parent, anchor, edge)
        self.statuses: dict[str, set[str]] = {}
        self.exempted = 0
        for (s, t), categories in self.edges.items():
            for c in categories:
                self._record((s, t, c))
        self.arrived = [n for n in arrived if nodes.get(n) in rules.movable]
        self._static: dict[tuple[str, str, str], bool] = {}
        self._mask = None
        self._dirty = True
        self._uncaused_cache = None
        self._short_cache = None  # _short(): it changes only with a link or a status
        self._status_bounds = {b.when for b in rules.bounds if b.when is not None}
        self._hand_exempt = rules.hand_exempt()

    def _record(self, triple):
        u, v, c = triple
        if u == v:
            self.statuses.setdefault(u, set()).add(c)
            return
        for child, parent, anchor in self.rules.links_of(self.nodes, triple):
            self.parents.setdefault(child, set()).add(parent)
            self.links.append((child, parent, anchor, c))

    def add(self, triple: tuple[str, str, str]) -> None:
        """The module adds ``triple``."""
        u, v, c = triple
        self.edges.setdefault((u, v), set()).add(c)
        links = len(self.links)
        self._record(triple)
        self._uncaused_cache = None
        if u == v or len(self.links) != links:
            self._short_cache = None
        if self.arrived and u != v:
            self._dirty = True  # a new cause changes what an arrived item may be attached to
        if (u == v and c in self._status_bounds) or (u != v and self.rules.attaching.get(
                (self.nodes[u], self.nodes[v], c))):
            self._dirty = True

    def allowed(self, triple) -> bool:
        u, v, c = triple
        return (self.nodes[u], self.nodes[v], c) in self.rules.allowed

    # -- bounds -------------------------------------------------------------------------------------------

    def _applies(self, bound: Bound, node: str) -> bool:
        return bound.when is None or bound.when in self.statuses.get(node, ())

    def _partners(self, bound: Bound, node: str, extra: tuple = ()) -> set[str]:
        out = set()
        for child, parent, anchor, edge in (*self.links, *extra):
            if bound.counts(anchor, edge) and (child if bound.role == "child" else parent) == node:
                out.add(parent if bound.role == "child" else child)
        return out

    def _over(self, bound: Bound, node: str, partners: set[str]) -> bool:
        most = bound.most.get(self.nodes[node])
        if most is None or not self._applies(bound, node):
            return False
        if bound.needs and not any(self.nodes[p] in bound.needs for p in partners):
            return False
        return len([p for p in partners if self.nodes[p] not in bound.exempt]) > most

    def barred(self, triple: tuple[str, str, str]) -> bool:
        """Whether the spec forbids adding ``triple`` now."""
        if not self._allowed_static(triple):
            return True
        u, v, c = triple
        if u == v:  # a status: bounds that start to apply with it (standing is not seated)
            for bound in self.rules.bounds:
                if bound.when == c and self._over_with_status(bound, u):
                    return True
            return False
        new = self.rules.links_of(self.nodes, triple)
        for child, parent, anchor in new:
            if self.parents.get(child, set()) - {parent}:
                return True  # one parent per child
            if child in self._uncaused() and not self._mends_cause(triple, [child]):
                return True  # an item that enters is attached where it has a cause, or not yet
            if (self.rules.reserve_hands and anchor == "hand" and child not in self._uncaused()
                    and self.nodes[child] not in self._hand_exempt
                    and self._free_hands(parent) - 1 < self._needing_hands(parent)):
                return True  # the last free hand is kept for an item that entered without a cause
        if not new:
            return False
        extra = tuple((child, parent, anchor, c) for child, parent, anchor in new)
        for bound in self.rules.bounds:
            if not any(bound.counts(anchor, c) for _, _, anchor in new):
                continue
            for child, parent, anchor in new:
                node = child if bound.role == "child" else parent
                if bound.counts(anchor, c) and self._over(bound, node, self._partners(bound, node, extra)):
                    return True
        return False

    def _over_with_status(self, bound: Bound, node: str) -> bool:
        statuses = self.statuses.setdefault(node, set())
        if bound.when in statuses:  # already there (an added candidate's own mask is recomputed too): no change
            return self._over(bound, node, self._partners(bound, node))
        statuses.add(bound.when)
        try:
            return self._over(bound, node, self._partners(bound, node))
        finally:
            statuses.discard(bound.when)

    def barred_mask(self, candidates: list[tuple[str, str, str]]) -> np.ndarray:
        """:meth:`barred` of every candidate; recomputed only after an addition that can change it (a link, or a
        status that a bound depends on)."""
        key = (id(candidates), len(candidates))
        if self._mask is None or self._mask[0] != key:
            static = np.fromiter((self._allowed_static(t) for t in candidates), dtype=bool, count=len(candidates))
            # what can change: attachments (parents, bounds, causes) and statuses a bound depends on; any other
            # candidate is barred exactly when the spec does not allow it (barred() says no more of it)
            dynamic = [i for i, (u, v, c) in enumerate(candidates) if static[i] and (
                c in self._status_bounds if u == v else (self.nodes[u], self.nodes[v], c) in self.rules.attaching)]
            mask = ~static
            for i in dynamic:
                mask[i] = self.barred(candidates[i])
            lower = self._lower_candidates(candidates) if self.rules.lower_bounds else []
            self._mask = (key, mask, dynamic, lower)
        elif self._dirty:
            mask, dynamic = self._mask[1], self._mask[2]
            for i in dynamic:
                mask[i] = self.barred(candidates[i])
        self._dirty = False
        return self._seats_kept(candidates, self._mask[1], self._mask[3])

    def _lower_candidates(self, candidates) -> list:
        """Per lower bound that holds with a status: the candidates adding that status, and those adding a link
        it counts (``(index, node, partner)``)."""
        out = []
        for bound in self.rules.bounds:
            if bound.least <= 0 or bound.when is None:
                continue
            statuses, links, conflicts = [], [], []
            # statuses that forbid what the bound needs (walking is not seated)
            against = {b.when for b in self.rules.bounds if b.when is not None and b.role == bound.role
                       and b.links & bound.links and b.least == 0}
            for i, (u, v, c) in enumerate(candidates):
                if not self._allowed_static((u, v, c)):
                    continue
                if u == v:
                    if c == bound.when:
                        statuses.append((i, u))
                    elif c in against and any(b.when == c and b.most.get(self.nodes[u]) == 0 for b in self.rules.bounds
                                              if b.links & bound.links and b.role == bound.role):
                        conflicts.append((i, u))
                    continue
                for child, parent, anchor in self.rules.links_of(self.nodes, (u, v, c)):
                    if bound.counts(anchor, c):
                        links.append((i, child, parent) if bound.role == "child" else (i, parent, child))
            if statuses or links or conflicts:
                out.append((bound, statuses, links, conflicts))
        return out

    def _seats_kept(self, candidates, mask: np.ndarray, lower: list) -> np.ndarray:
        """``mask`` with what a lower bound that holds with a status (``sitting`` needs a seat) bars besides: the
        status where the node has no such link and the open candidates leave none for it (every seat taken, or
        kept for sitters that have none yet); a link for a node that needs none that takes the last partner
        (seat) a node short of the bound could still take; and, for a node short of it, a status that forbids
        such links (a sitter without a seat does not start walking)."""
        if not lower:
            return mask
        out = mask.copy()
        for bound, statuses, links, conflicts in lower:
            options: dict[str, set[str]] = {}
            for j, node, partner in links:
                u, v, c = candidates[j]
                if not mask[j] and c not in self.edges.get((u, v), ()):
                    options.setdefault(node, set()).add(partner)
            short = [n for b, n in self._short() if b is bound]
            free = set().union(*(options.get(n, ()) for n in short)) if short else set()
            for i, node in statuses:
                if out[i] or node in short:
                    continue
                if len([p for p in self._partners(bound, node) if self.nodes[p] not in bound.exempt]) >= bound.least:
                    continue
                mine = options.get(node, set())
                if not mine or len(free | mine) < len(short) + 1:
                    out[i] = True
            for i, node in conflicts:  # a sitter without a seat does not start walking: it could never sit
                if node in short:
                    out[i] = True
            if short:
                for j, node, partner in links:
                    if not out[j] and node not in short and partner in free and len(free) - 1 < len(short):
                        out[j] = True
        return out

    def _allowed_static(self, triple) -> bool:
        allowed = self._static.get(triple)
        if allowed is None:
            allowed = self._static[triple] = self.allowed(triple)
        return allowed

    # -- what must still come ------------------------------------------------------------------------------

    def _chain(self, node: str) -> list[str]:
        chain, todo = [], [node]
        while todo:
            n = todo.pop()
            if n in chain:
                continue
            chain.append(n)
            todo.extend(self.parents.get(n, ()))
        return chain

    def caused(self, item: str) -> bool:
        """The causality metric's test (:func:`generator.metrics.item_causes`): carried, or at a source."""
        chain = self._chain(item)
        if any(self.nodes[n] in self.rules.characters for n in chain[1:]):
            return True
        linked = set(chain)
        wanted = self.nodes[item]
        neighbours = linked - {item}
        for (s, t), categories in self.edges.items():
            if categories and (s in linked) != (t in linked):
                neighbours.add(t if s in linked else s)
        return any(wanted in self.rules.produces.get(self.nodes[n], ()) for n in neighbours)

    def _short(self) -> list[tuple[Bound, str]]:
        if self._short_cache is None:
            self._short_cache = self._short_now()
        return self._short_cache

    def _short_now(self) -> list[tuple[Bound, str]]:
        out = []
        for bound in self.rules.bounds:
            if bound.least <= 0:
                continue
            for node, category in self.nodes.items():
                if category in bound.most and self._applies(bound, node):
                    partners = self._partners(bound, node)
                    if bound.needs and not any(self.nodes[p] in bound.needs for p in partners):
                        continue
                    if len([p for p in partners if self.nodes[p] not in bound.exempt]) < bound.least:
                        out.append((bound, node))
        return out

    def _free_hands(self, character: str) -> int:
        most = self.rules.hand_bound(self.nodes[character])
        if most is None:
            return 10**6
        return most - len({child for child, parent, anchor, _ in self.links if parent == character
                           and anchor == "hand" and self.nodes[child] not in self._hand_exempt})

    def _needing_hands(self, character: str) -> int:
        """The uncaused arrived items only ``character`` may still hold (no other character has a free hand)."""
        others = [n for n, c in self.nodes.items() if c in self.rules.characters and n != character
                  and self._free_hands(n) > 0]
        return sum(self.rules.may_hold(self.nodes[character], self.nodes[item])
                   and self.nodes[item] not in self._hand_exempt
                   and not any(self.rules.may_hold(self.nodes[n], self.nodes[item]) for n in others)
                   for item in self._uncaused())

    def _uncaused(self) -> list[str]:
        if self._uncaused_cache is None:
            self._uncaused_cache = [n for n in self.arrived if not self.caused(n)]
        return self._uncaused_cache

    def must_continue(self, candidates: list[tuple[str, str, str]], barred: np.ndarray) -> bool:
        """STOP is barred while an arrived item has no cause, or a node is short of a lower bound, and an open
        candidate would mend it."""
        uncaused = self._uncaused()
        short = self._short()
        if not uncaused and not short:
            return False
        for i, triple in enumerate(candidates):
            if barred[i]:
                continue
            u, v, c = triple
            if uncaused and u != v and self._mends_cause(triple, uncaused):
                return True
            for bound, node in short:
                if node in (u, v) and any(bound.counts(anchor, c) and (child if bound.role == "child" else parent)
                                          == node for child, parent, anchor in self.rules.links_of(self.nodes, triple)):
                    return True
        return False

    def _mends_cause(self, triple, uncaused) -> bool:
        u, v, c = triple
        touched = [n for n in uncaused if n in (u, v) or set(self._chain(n)) & {u, v}]
        if not touched:
            return False
        saved_edges, saved_parents, saved_links, dirty = self.edges, self.parents, self.links, self._dirty
        cache, short = self._uncaused_cache, self._short_cache
        self.edges = {pair: set(cs) for pair, cs in self.edges.items()}
        self.parents = {child: set(ps) for child, ps in self.parents.items()}
        self.links = list(self.links)
        try:
            self.add(triple)
            return any(self.caused(n) for n in touched)
        finally:
            self.edges, self.parents, self.links, self._dirty = saved_edges, saved_parents, saved_links, dirty
            self._uncaused_cache, self._short_cache = cache, short


def foreign_barred(rules: SpecRules, categories: Iterable[str]) -> np.ndarray:
    """The add-nodes module's barred categories (in ``categories`` order) of every transition, the first included:
    those the venue's spec does not have (a model of several venues adds no bun to a barber shop). None barred
    for rules of a checkpoint written before :attr:`SpecRules.known`."""
    categories = list(categories)
    if rules.known is None:
        return np.zeros(len(categories), dtype=bool)
    return np.array([c not in rules.known for c in categories], dtype=bool)


class DeleteState:
    """One delete-edges module's graph under the rules: STOP is barred while a node falls short of a lower bound
    that holds with a status (``sitting`` needs a seat) and deleting that status, an open candidate, would mend it.

    The add-edges module cannot delete a status, and no transition of the training data moves a sitter from one
    seat to another while it stays seated, so a sitter whose seat link went (or whose seat was deleted in the
    delete-nodes module) stops sitting in the same transition. ``nodes`` and ``edges``: the graph when the module
    starts (not changed here)."""

    def __init__(self, rules: SpecRules, nodes: Mapping[str, str], edges: Mapping[tuple[str, str], set[str]]):
        self.rules = rules
        self.nodes = nodes
        self.bounds = [b for b in rules.bounds if b.least > 0 and b.when is not None] if rules.lower_bounds else []
        self.statuses = {s: set(cs) for (s, t), cs in edges.items() if s == t} if self.bounds else {}
        self.links: dict[tuple[str, str, str], tuple[tuple[str, str, str], ...]] = {}
        if self.bounds:
            for (s, t), cs in edges.items():
                for c in cs:
                    if s != t and (links := rules.links_of(nodes, (s, t, c))):
                        self.links[(s, t, c)] = links
        self._short: list[tuple[str, str]] | None = None

    def remove(self, triple: tuple[str, str, str]) -> None:
        """The module deletes ``triple``."""
        if not self.bounds:
            return
        u, v, c = triple
        if u == v:
            self.statuses.get(u, set()).discard(c)
        else:
            self.links.pop(triple, None)
        self._short = None

    def short(self) -> list[tuple[str, str]]:
        """``(node, status)`` of every node short of a lower bound that holds with ``status``."""
        if self._short is None:
            self._short = []
            for bound in self.bounds:
                for node, category in self.nodes.items():
                    if category not in bound.most or bound.when not in self.statuses.get(node, ()):
                        continue
                    partners = {(parent if bound.role == "child" else child)
                                for (_, _, c), links in self.links.items() for child, parent, anchor in links
                                if bound.counts(anchor, c) and (child if bound.role == "child" else parent) == node}
                    if bound.needs and not any(self.nodes[p] in bound.needs for p in partners):
                        continue
                    if len([p for p in partners if self.nodes[p] not in bound.exempt]) < bound.least:
                        self._short.append((node, bound.when))
        return self._short

    def must_continue(self, candidates: list[tuple[str, str, str]], blocked) -> bool:
        """Whether STOP is barred: a node is short (:meth:`short`) and deleting its status is an open candidate
        (``blocked[i]``: candidate i is not)."""
        short = self.short()
        if not short:
            return False
        wanted = {(node, node, status) for node, status in short}
        return any(not blocked[i] and t in wanted for i, t in enumerate(candidates))


def entry_barred(rules: SpecRules, categories: Iterable[str], nodes: Mapping[str, str],
                 edges: Mapping[tuple[str, str], set[str]], added: Iterable[str],
                 support: Mapping[tuple[str, str], Iterable[str]] | None = None) -> np.ndarray:
    """The add-nodes module's barred categories (in ``categories`` order): a movable item may enter after the
    first keyframe only where it can have a cause — a node here produces it, or a character that may hold it
    has a hand free for it (the hand bound, less what it holds and the items already added in this module that
    no source here produces). ``nodes``: the graph now (the items added so far included); ``edges``: its edges.
    With ``support`` (the add-edges module's candidates per category pair) and ``rules.entry_supported``, a
    source or a hand counts only where a candidate edge joins it to the item (the model cannot give a cause
    through an edge it never chooses one by one)."""
    strict = support is not None and rules.entry_supported

    def joined(a: str, b: str) -> bool:
        return not strict or bool(support.get((a, b))) or bool(support.get((b, a)))

    def holds(character: str, item: str) -> bool:  # a candidate edge that puts the item in the character's hand
        if not (strict and rules.entry_held):
            return joined(character, item)
        return any(end == "v" for c in support.get((character, item), ())
                   for end, _ in rules.attaching.get((character, item, c), ()))

    produced = {item for c in set(nodes.values()) for item in rules.produces.get(c, ()) if joined(item, c)}
    hand = {}
    for bound in rules.bounds:
        if bound.role == "parent" and "hand" in bound.links and bound.when is None:
            for category, most in bound.most.items():
                if most is not None:
                    hand[category] = min(hand.get(category, most), most)
    exempt = rules.hand_exempt()  # menus stack: they take no hand
    held: dict[str, set[str]] = {}
    for (s, t), cs in edges.items():
        for c in cs:
            if s != t:
                for child, parent, anchor in rules.links_of(nodes, (s, t, c)):
                    if anchor == "hand" and nodes[child] not in exempt:
                        held.setdefault(parent, set()).add(child)
    free = {n: hand.get(c, 10**6) - len(held.get(n, ())) for n, c in nodes.items() if c in rules.characters}
    pending = sum(nodes[n] in rules.movable and nodes[n] not in produced and nodes[n] not in exempt for n in added)
    out = []
    for category in categories:
        if category not in rules.movable or category in produced:
            out.append(False)
            continue
        holders = [f for n, f in free.items() if rules.may_hold(nodes[n], category) and holds(nodes[n], category)]
        if category in exempt:  # a hand that holds anything holds one more of these
            out.append(not holders)
            continue
        out.append(sum(max(f, 0) for f in holders) <= pending)
    return np.array(out, dtype=bool)


def rules_for(sequences, vocabulary) -> dict[str, SpecRules]:
    """The rules of every venue of ``sequences`` that has a shipped spec (others: none, with no mask)."""
    out = {}
    for venue in sorted({s.snippet.venue for s in sequences}):
        try:
            spec = load_spec(shipped_spec(venue))
        except UserError:
            continue
        out[venue] = SpecRules.from_spec(spec, vocabulary)
    return out
