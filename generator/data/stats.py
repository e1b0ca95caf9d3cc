"""``snippet data stats FILE``: what a dataset holds, as tables or ``--json``.

Counts per label, split, source and venue; node categories (node occurrences over all keyframes) and edge
categories (stored edges over all keyframes, statuses marked; an interaction's reverse is implicit and not
counted); keyframes per sequence; edits per transition (section 5.4's four sets, between consecutive
keyframes of a sequence).

Examples
--------
>>> from generator.dataset import Sequence
>>> from snippet.model import KeyframeDescription, Snippet
>>> g1 = KeyframeDescription.build([("c", "chef"), ("o", "onion")], [("c", "o", "hold")])
>>> g2 = KeyframeDescription.build([("c", "chef")], [("c", "c", "walking")])
>>> s = dataset_stats([Sequence("1", "train", Snippet("cook", "kitchen", (g1, g2), source="test"))])
>>> s["labels"], s["node_categories"], s["keyframes_per_sequence"]
({'cook': 1}, {'chef': 2, 'onion': 1}, {'min': 2, 'median': 2, 'max': 2, 'mean': 2.0})
>>> s["edits_per_transition"]["deleted_nodes"]["max"], s["edits_per_transition"]["added_edges"]["max"]
(1, 1)
"""

from __future__ import annotations

import statistics
from collections import Counter
from collections.abc import Iterable

from dsl.errors import did_you_mean
from generator.dataset import SPLITS, Sequence
from generator.transitions import sequence_transitions
from snippet.text import format_table

EDITS = ("deleted_nodes", "deleted_edges", "added_nodes", "added_edges")


def spec_problem(data: dict, specs) -> str | None:
    """What a dataset line (``data``, valid against the schema) uses that its venue's spec (the one of ``specs``
    whose ``venue`` it is) lacks: the venue itself, a node category, an edge category, a status on an edge
    between two nodes or an interaction on a self edge. Returns ``$.json.path: message``, with the line's own
    indices, naming the instance or the edge and the closest names; None when the spec has everything.

    Examples
    --------
    >>> from dsl.spec import load_spec
    >>> kitchen = load_spec("specs/kitchen.yaml")
    >>> line = {"venue": "kitchen", "keyframes": [{"nodes": [{"id": "c", "category": "chef"},
    ...         {"id": "o", "category": "onion"}], "edges": [{"source": "c", "target": "o", "categories": ["holds"]}]}]}
    >>> print(spec_problem(line, [kitchen]))
    $.keyframes[0].edges[0] (c -> o, 'holds'): edge category 'holds' is not in the kitchen's spec \
(specs/kitchen.yaml); did you mean 'hold'?
    """
    spec = next((s for s in specs if s.venue == data["venue"]), None)
    if spec is None:
        venues = ", ".join(repr(s.venue) for s in specs)
        return f"$.venue: {data['venue']!r}, and no spec given is of that venue (theirs: {venues})"
    where = f"the {spec.venue}'s spec ({spec.path})"
    for k, frame in enumerate(data["keyframes"]):
        for i, node in enumerate(frame["nodes"]):
            if node["category"] not in spec.categories:
                return (f"$.keyframes[{k}].nodes[{i}] ({node['id']!r}): node category {node['category']!r} is not "
                        f"in {where}; {did_you_mean(node['category'], spec.categories)}")
        for j, edge in enumerate(frame.get("edges", [])):
            is_self = edge["source"] == edge["target"]
            for category in edge["categories"]:
                definition = spec.edges.get(category)
                named = f"$.keyframes[{k}].edges[{j}] ({edge['source']} -> {edge['target']}, {category!r})"
                if definition is None:
                    kind = "status" if is_self else "edge"
                    names = [e.name for e in spec.edges.values() if e.is_self == is_self]
                    return f"{named}: {kind} category {category!r} is not in {where}; {did_you_mean(category, names)}"
                if definition.is_self and not is_self:
                    return f"{named}: {category!r} is a status of one instance (source = target), not an interaction"
                if is_self and not definition.is_self:
                    return f"{named}: {category!r} is an interaction between two instances, not a status"
    return None


def _summary(values: list[int]) -> dict:
    if not values:
        return {"min": 0, "median": 0, "max": 0, "mean": 0.0}
    median = statistics.median(values)
    return {"min": min(values), "median": int(median) if median == int(median) else median, "max": max(values),
            "mean": round(statistics.fmean(values), 3)}


def _by_count(counter: Counter) -> dict:
    return dict(sorted(counter.items(), key=lambda kv: (-kv[1], kv[0])))


def dataset_stats(sequences: Iterable[Sequence]) -> dict:
    """The statistics of a dataset as plain data (deterministic)."""
    sequences = list(sequences)
    labels, splits, sources, venues = Counter(), Counter(), Counter(), Counter()
    nodes, interactions, statuses = Counter(), Counter(), Counter()
    frames_per_sequence = []
    edits = {name: [] for name in EDITS}
    edits["total"] = []
    for sequence in sequences:
        snippet = sequence.snippet
        labels[snippet.label] += 1
        splits[sequence.split] += 1
        sources[snippet.source] += 1
        venues[snippet.venue] += 1
        frames_per_sequence.append(len(snippet.keyframes))
        for frame in snippet.keyframes:
            nodes.update(n.category for n in frame.nodes)
            for edge in frame.edges:
                (statuses if edge.is_self else interactions).update(edge.categories)
        for t in sequence_transitions(snippet.keyframes):
            for name in EDITS:
                edits[name].append(len(getattr(t, name)))
            edits["total"].append(t.size)
    return {
        "sequences": len(sequences),
        "keyframes": sum(frames_per_sequence),
        "transitions": len(edits["total"]),
        "labels": _by_count(labels),
        "splits": {s: splits[s] for s in SPLITS},
        "sources": _by_count(sources),
        "venues": _by_count(venues),
        "node_categories": _by_count(nodes),
        "edge_categories": _by_count(interactions),
        "status_categories": _by_count(statuses),
        "keyframes_per_sequence": _summary(frames_per_sequence),
        "edits_per_transition": {name: _summary(values) for name, values in edits.items()},
    }


def format_stats(path: str, stats: dict) -> str:

    def counts(title: str, mapping: dict) -> str:
        return format_table([title, "count"], [[name, str(n)] for name, n in mapping.items()])

    def summary_row(name: str, s: dict) -> list[str]:
        return [name, str(s["min"]), f"{s['median']:g}", str(s["max"]), f"{s['mean']:g}"]

    parts = [f"{path}: {stats['sequences']} sequences, {stats['keyframes']} keyframes, "
             f"{stats['transitions']} transitions",
             counts("label", stats["labels"]), counts("split", stats["splits"]), counts("source", stats["sources"]),
             counts("venue", stats["venues"]), counts("node category", stats["node_categories"]),
             counts("edge category", stats["edge_categories"]), counts("status", stats["status_categories"]),
             format_table(["per sequence", "min", "median", "max", "mean"],
                          [summary_row("keyframes", stats["keyframes_per_sequence"])]),
             format_table(["per transition", "min", "median", "max", "mean"],
                          [summary_row(name.replace("_", " "), s)
                           for name, s in stats["edits_per_transition"].items()])]
    return "\n\n".join(parts)
