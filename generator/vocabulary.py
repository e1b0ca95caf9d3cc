"""What a generator knows: node and edge categories, activity labels, and the support seen in training.

Built from a training set, stored in the checkpoint as plain lists (``to_dict``/``from_dict``), so a model
never depends on a spec or a dataset file being present when it samples.

Edge categories are split by how they occur: a category seen on a self edge is a *status*
(``E_self``), one seen between two nodes an *interaction* (``E_ia``). Reverse interactions (``f_ia``) need no
names here: message passing gives every interaction a second embedding for the reverse direction.

The *support* is what sampling is restricted to, all of it learned from the train split:

- the node categories seen with each label, and the (source category, target category, edge category)
  triples seen in each venue;
- how each kind of node *enters* a sequence (:meth:`GeneratorVocabulary.introductions_of`): the edges a node
  of that category carries in the keyframe that adds it, after the first keyframe. Where nearly every such
  node arrives the same few ways (an onion is held by a chef; a soup is inside a pot), a sampled node must
  arrive one of those ways — so items do not appear from nowhere, the paper's named failure;
- which edge *signatures* (direction and category, ``("out", "hold")``) a node of each category carries
  together, or twice (:meth:`GeneratorVocabulary.signatures_of`): an item is never in a hand and on a
  counter at once, never held by two characters, a chef never stands and walks at once;
- which pairs of a category's outgoing interactions always point at one target when a node carries both
  (:meth:`GeneratorVocabulary.co_targets_of`): a chef is ``on the side of``, ``looks at`` and is ``in
  contact with`` one fixture, never three different ones (seen at least :data:`CO_TARGET_SUPPORT` times
  with no exception).

Likelihoods (training, NLL) are never restricted, so a test sequence with an unseen combination still has a
finite NLL.

Examples
--------
>>> from snippet.model import KeyframeDescription, Snippet
>>> from generator.dataset import Sequence
>>> g = KeyframeDescription.build([("c", "chef"), ("o", "onion")], [("c", "o", "hold"), ("c", "c", "walking")])
>>> vocab = GeneratorVocabulary.from_sequences([Sequence("s", "train", Snippet("cook", "kitchen", (g,), source="x"))])
>>> vocab.node_categories, vocab.interactions, vocab.statuses
(('chef', 'onion'), ('hold',), ('walking',))
>>> vocab.edge_index["walking"], vocab.n_edge_categories
(1, 2)
>>> GeneratorVocabulary.from_dict(vocab.to_dict()) == vocab
True
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

from generator.errors import DatasetError


@dataclass(frozen=True)
class GeneratorVocabulary:
    node_categories: tuple[str, ...]
    interactions: tuple[str, ...]
    statuses: tuple[str, ...]
    labels: tuple[str, ...]
    label_venues: tuple[str, ...]  # the venue of each label (its most common one in training)
    label_node_categories: tuple[tuple[str, ...], ...]  # per label: node categories seen with it
    venue_triples: tuple[tuple[str, tuple[tuple[str, str, str], ...]], ...]  # per venue: (cat u, cat v, edge cat)
    # per node category: the (direction, edge category, other category) ways it enters a sequence
    introductions: tuple[tuple[str, tuple[tuple[str, str, str], ...]], ...] = ()
    # per node category: signatures seen twice on one node, and pairs of signatures seen together
    repeated: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = ()
    together: tuple[tuple[str, tuple[tuple[tuple[str, str], tuple[str, str]], ...]], ...] = ()
    # per node category: pairs of outgoing interaction categories that always share their target
    co_targets: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = ()
    # per label: the most nodes of each category one training keyframe holds (a serve food has one table)
    label_counts: tuple[tuple[str, tuple[tuple[str, int], ...]], ...] = ()
    node_index: dict = field(init=False, repr=False, compare=False)
    edge_index: dict = field(init=False, repr=False, compare=False)
    label_index: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "node_index", {c: i for i, c in enumerate(self.node_categories)})
        object.__setattr__(self, "edge_index", {c: i for i, c in enumerate(self.edge_categories)})
        object.__setattr__(self, "label_index", {c: i for i, c in enumerate(self.labels)})

    @property
    def edge_categories(self) -> tuple[str, ...]:
        """Interactions first, then statuses: the index of an edge category in every edge table."""
        return self.interactions + self.statuses

    @property
    def n_edge_categories(self) -> int:
        return len(self.interactions) + len(self.statuses)

    def venue_of(self, label: str) -> str:
        return self.label_venues[self.label_index[label]]

    def categories_of(self, label: str) -> tuple[str, ...]:
        return self.label_node_categories[self.label_index[label]]

    def most_of(self, label: str) -> dict[str, int]:
        """The most nodes of each category one training keyframe of ``label`` holds; empty for a checkpoint
        written before the field existed (no bound)."""
        return dict(dict(self.label_counts).get(label, ()))

    def triples_of(self, venue: str) -> tuple[tuple[str, str, str], ...]:
        return dict(self.venue_triples).get(venue, ())

    def introductions_of(self, category: str) -> frozenset[tuple[str, str, str]]:
        """The ways a node of ``category`` enters a sequence; empty when it has no consistent way."""
        return frozenset(dict(self.introductions).get(category, ()))

    def signatures_of(self, category: str) -> tuple[frozenset, frozenset]:
        """(signatures seen twice on one node, pairs of signatures seen together) for ``category``."""
        return (frozenset(dict(self.repeated).get(category, ())),
                frozenset(frozenset(p) for p in dict(self.together).get(category, ())))

    def co_targets_of(self, category: str) -> frozenset[frozenset[str]]:
        """Pairs of outgoing interaction categories a node of ``category`` only ever carries to one target."""
        return frozenset(frozenset(pair) for pair in dict(self.co_targets).get(category, ()))

    @classmethod
    def from_sequences(cls, sequences: Iterable) -> GeneratorVocabulary:
        """The vocabulary of a dataset's sequences (all splits: a category only in the test split still gets
        an embedding, untrained, so its NLL is finite); the support comes from the train split alone."""
        nodes: set[str] = set()
        interactions: set[str] = set()
        statuses: set[str] = set()
        venues: dict[str, Counter] = {}
        label_nodes: dict[str, set[str]] = {}
        most: dict[str, Counter] = {}
        triples: dict[str, set[tuple[str, str, str]]] = {}
        for sequence in sequences:
            snippet = sequence.snippet
            venues.setdefault(snippet.label, Counter())[snippet.venue] += 1
            seen_nodes = label_nodes.setdefault(snippet.label, set())
            seen_triples = triples.setdefault(snippet.venue, set())
            train = sequence.split == "train"
            bound = most.setdefault(snippet.label, Counter())
            for frame in snippet.keyframes:
                for node in frame.nodes:
                    nodes.add(node.category)
                    if train:
                        seen_nodes.add(node.category)
                if train:
                    for category, n in Counter(node.category for node in frame.nodes).items():
                        bound[category] = max(bound[category], n)
                for edge in frame.edges:
                    (statuses if edge.is_self else interactions).update(edge.categories)
                    if train:
                        u, v = frame.node(edge.source).category, frame.node(edge.target).category
                        seen_triples.update((u, v, c) for c in edge.categories)
        train_set = [s for s in sequences if s.split == "train"]
        introductions, repeated, together = _structure(train_set)
        both = interactions & statuses
        if both:
            raise DatasetError(f"edge categories {sorted(both)} occur both as statuses (self edges) and as "
                               "interactions; a category must be one or the other")
        if not venues:
            raise DatasetError("no sequences to build a vocabulary from")
        labels = tuple(sorted(venues))
        return cls(tuple(sorted(nodes)), tuple(sorted(interactions)), tuple(sorted(statuses)), labels,
                   tuple(venues[label].most_common(1)[0][0] for label in labels),
                   tuple(tuple(sorted(label_nodes[label])) for label in labels),
                   tuple((venue, tuple(sorted(t))) for venue, t in sorted(triples.items())),
                   introductions, repeated, together, _co_targets(train_set),
                   tuple((label, tuple(sorted(most[label].items()))) for label in labels))

    def to_dict(self) -> dict:
        return {"node_categories": list(self.node_categories), "interactions": list(self.interactions),
                "statuses": list(self.statuses), "labels": list(self.labels), "label_venues": list(self.label_venues),
                "label_node_categories": [list(c) for c in self.label_node_categories],
                "venue_triples": [[venue, [list(t) for t in triples]] for venue, triples in self.venue_triples],
                "introductions": [[c, [list(p) for p in ways]] for c, ways in self.introductions],
                "repeated": [[c, [list(x) for x in sigs]] for c, sigs in self.repeated],
                "together": [[c, [[list(a), list(b)] for a, b in pairs]] for c, pairs in self.together],
                "co_targets": [[c, [list(p) for p in pairs]] for c, pairs in self.co_targets],
                # absent where empty: a checkpoint written before the field reads back as it was stored
                **({"label_counts": [[label, [list(p) for p in counts]] for label, counts in self.label_counts]}
                   if self.label_counts else {})}

    @classmethod
    def from_dict(cls, data: dict) -> GeneratorVocabulary:
        return cls(tuple(data["node_categories"]), tuple(data["interactions"]), tuple(data["statuses"]),
                   tuple(data["labels"]), tuple(data["label_venues"]),
                   tuple(tuple(c) for c in data["label_node_categories"]),
                   tuple((venue, tuple(tuple(t) for t in triples)) for venue, triples in data["venue_triples"]),
                   tuple((c, tuple(tuple(p) for p in ways)) for c, ways in data["introductions"]),
                   tuple((c, tuple(tuple(x) for x in sigs)) for c, sigs in data["repeated"]),
                   tuple((c, tuple((tuple(a), tuple(b)) for a, b in pairs)) for c, pairs in data["together"]),
                   # checkpoints written before the field existed sample without the rule
                   tuple((c, tuple(tuple(p) for p in pairs)) for c, pairs in data.get("co_targets", ())),
                   tuple((label, tuple((c, int(n)) for c, n in counts))
                         for label, counts in data.get("label_counts", ())))


CO_TARGET_SUPPORT = 20  # keyframes a pair must be seen in, always on one target, to become a rule
INTRODUCTION_SHARE = 0.05  # a way of entering counts when at least this share of a category's arrivals use it
INTRODUCTION_COVER = 0.95  # a category has a rule when those ways cover at least this share of its arrivals


def signatures(frame, node: str) -> list[tuple[str, str]]:
    """The (direction, edge category) of every edge at ``node``: ``out``, ``in``, or ``self`` for statuses."""
    out = []
    for edge in frame.edges:
        if edge.is_self:
            direction = "self" if edge.source == node else None
        else:
            direction = "out" if edge.source == node else "in" if edge.target == node else None
        if direction is not None:
            out.extend((direction, c) for c in sorted(edge.categories))
    return out


def _structure(train) -> tuple:
    arrivals: dict[str, list[set]] = {}  # per category: the ways each arriving node carried
    repeated: dict[str, set] = {}
    together: dict[str, set] = {}
    for sequence in train:
        frames = sequence.snippet.keyframes
        for k, frame in enumerate(frames):
            for node in frame.nodes:
                seen: set = set()
                for sig in signatures(frame, node.id):
                    if sig in seen:
                        repeated.setdefault(node.category, set()).add(sig)
                    seen.add(sig)
                pairs = together.setdefault(node.category, set())
                pairs.update((a, b) for a in seen for b in seen if a < b)
                if k == 0 or node.id in frames[k - 1]:
                    continue
                here = set()
                for edge in frame.edges:
                    if edge.is_self:
                        continue
                    if edge.source == node.id:
                        here.update(("out", c, frame.node(edge.target).category) for c in edge.categories)
                    elif edge.target == node.id:
                        here.update(("in", c, frame.node(edge.source).category) for c in edge.categories)
                arrivals.setdefault(node.category, []).append(here)
    rules = []
    for category, each in sorted(arrivals.items()):
        counts: dict[tuple[str, str, str], int] = {}
        for here in each:
            for way in here:
                counts[way] = counts.get(way, 0) + 1
        common = {w for w, count in counts.items() if count >= INTRODUCTION_SHARE * len(each)}
        covered = sum(bool(here & common) for here in each)
        if common and covered >= INTRODUCTION_COVER * len(each):
            rules.append((category, tuple(sorted(common))))
    return (tuple(rules), tuple((c, tuple(sorted(s))) for c, s in sorted(repeated.items()) if s),
            tuple((c, tuple(sorted(s))) for c, s in sorted(together.items()) if s))


def _co_targets(train) -> tuple:
    """Per category, the pairs of outgoing interaction categories that, whenever a node carries both, point at
    one target — seen on at least :data:`CO_TARGET_SUPPORT` nodes, never otherwise."""
    same: Counter = Counter()
    different: Counter = Counter()
    for sequence in train:
        for frame in sequence.snippet.keyframes:
            out: dict[str, list[tuple[str, str]]] = {}
            for edge in frame.edges:
                if not edge.is_self:
                    out.setdefault(edge.source, []).extend((c, edge.target) for c in edge.categories)
            for node, edges in out.items():
                category = frame.node(node).category
                targets: dict[str, set[str]] = {}
                for c, target in edges:
                    targets.setdefault(c, set()).add(target)
                names = sorted(targets)
                for i, a in enumerate(names):
                    for b in names[i + 1:]:
                        key = (category, a, b)
                        if len(targets[a]) == 1 and targets[a] == targets[b]:
                            same[key] += 1
                        else:
                            different[key] += 1
    rules: dict[str, list[tuple[str, str]]] = {}
    for (category, a, b), count in sorted(same.items()):
        if count >= CO_TARGET_SUPPORT and not different[(category, a, b)]:
            rules.setdefault(category, []).append((a, b))
    return tuple((c, tuple(pairs)) for c, pairs in sorted(rules.items()))
