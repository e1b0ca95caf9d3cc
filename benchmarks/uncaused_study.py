"""Why seed 1 of the venues model adds items without cause when sampled alone (issue 16): which items, how, why.

Reads the seed study's checkpoints (``benchmarks/seed_study.py``: ``--models``, ``venues-model-seed{0,1,2}.pt`` and
``venues-no-temporal-seed{0,1,2}.pt``) and measures, for each, with the generator's public API:

1. **The items.** ``snippet eval``'s draws (``--samples`` per label, sample j of label l from
   ``default_rng([0, 1, l, j])`` as :func:`generator.evaluate.generate` makes them; ``restrict=False``: the model
   alone) and :func:`generator.metrics.causality` over them, as ``snippet eval`` counts; then every item without
   cause: label, sample, keyframe, category, the edges it has when it first appears, and how its category
   arrives in the label's training sequences (:meth:`GeneratorVocabulary.introductions_of`, and the arrivals
   counted here).
2. **The decisions.** Each sequence with such an item drawn again with the same seed while recording every
   decision's probabilities (the draws are checked to be the same keyframes): the transition that added the
   items — what it deleted, each add-nodes decision (the probability of what was chosen, of STOP, the top five),
   and the add-edges module that followed (how many decisions against its budget, whether it ended by STOP or by
   the budget, STOP's probability before the spec's rules barred it, the probability the model gave the edges
   that would have given the items a cause). The other checkpoints' draws on the same sample seeds, side by side.
3. **Whether it is seed 1's or chance.** The same counts over ``--extra`` further sample seeds per label
   (j = samples .. samples + extra - 1; the items found there are traced too), with three counts of what the
   training data never shows: transitions after the first keyframe that add more nodes than any training
   transition of their label, nodes of a category that never enters a sequence of its label after the first
   keyframe in training, and nodes deleted of a category no training transition of the label deletes. And,
   teacher forced on the held-out splits (validation and test, the data's own decision orders from
   ``default_rng([0, 0, i])``), the probability each model's add-nodes and delete-nodes modules put on such a
   category in a transition after the first keyframe (under the spec's rules, as the model samples alone), and
   the NLL per label; the checkpoints' training curves.

Measures and records (``--out``, default ``benchmarks/results/uncaused-seed1.json``); asserts nothing. Run with
``make uncaused`` after ``make seeds`` (the checkpoints are not shipped): CPU, one torch thread, about 7 minutes
of CPU for the six checkpoints.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from collections import Counter
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from generator.checkpoint import load_model  # noqa: E402
from generator.dataset import read_dataset  # noqa: E402
from generator.encoding import encode, transition_nll  # noqa: E402
from generator.evaluate import _specs_for, json_safe, split  # noqa: E402
from generator.metrics import causality, item_causes  # noqa: E402
from generator.sampling import Sampler, edge_budget  # noqa: E402
from generator.transitions import AddEdge, AddNode, DeleteEdge, DeleteNode  # noqa: E402

VARIANTS = ("model", "no-temporal")
MODULES = {"delete_node_scores_of": "delete nodes", "delete_edge_scores_of": "delete edges",
           "add_node_scores": "add nodes", "add_edge_scores_of": "add edges"}


# -- what the training data shows ------------------------------------------------------------------------


def arrival_edges(frame, node: str) -> list[tuple[str, str, str]]:
    """The (direction, edge category, other end's category) of every edge between ``node`` and another node
    (statuses left out), as :meth:`GeneratorVocabulary.introductions_of` lists a category's ways of arriving."""
    out = set()
    for edge in frame.edges:
        if edge.is_self or node not in (edge.source, edge.target):
            continue
        direction, other = ("out", edge.target) if edge.source == node else ("in", edge.source)
        out.update((direction, c, frame.node(other).category) for c in edge.categories)
    return sorted(out)


def new_nodes(frames, k: int) -> list:
    before = frames[k - 1]
    return [node for node in frames[k].nodes if node.id not in before]


def gone_nodes(frames, k: int) -> list:
    after = frames[k]
    return [node for node in frames[k - 1].nodes if node.id not in after]


def training_arrivals(train) -> dict[str, dict]:
    """Per label: the categories that enter after the first keyframe (how often, with which edges) and those that
    leave, the most nodes one transition after the first keyframe adds, and how many such transitions there are."""
    out: dict[str, dict] = {}
    for sequence in train:
        frames, label = sequence.snippet.keyframes, sequence.snippet.label
        entry = out.setdefault(label, {"transitions": 0, "most_added": 0, "entering": Counter(), "ways": {},
                                       "leaving": Counter()})
        for k in range(1, len(frames)):
            added = new_nodes(frames, k)
            entry["leaving"].update(node.category for node in gone_nodes(frames, k))
            entry["transitions"] += 1
            entry["most_added"] = max(entry["most_added"], len(added))
            for node in added:
                entry["entering"][node.category] += 1
                ways = entry["ways"].setdefault(node.category, Counter())
                ways[" + ".join(" ".join(w) for w in arrival_edges(frames[k], node.id)) or "no edge"] += 1
    return out


# -- draws ----------------------------------------------------------------------------------------------


def draw(model, label_index: int, label: str, j: int):
    """Sample j of label ``label_index``, alone, exactly as ``snippet eval`` draws it."""
    return model.sample(label, np.random.default_rng([0, 1, label_index, j]), max_keyframes=20)


def uncaused_items(spec, frames) -> list[dict]:
    """Every movable item added after the first keyframe without a cause (:func:`item_causes`, as
    :func:`causality` counts them): where, what, and the edges it arrives with."""
    out = []
    for k in range(1, len(frames)):
        for node in new_nodes(frames, k):
            definition = spec.categories.get(node.category)
            if definition is None or "movable" not in definition.labels:
                continue
            if not item_causes(spec, frames, k, node.id):
                out.append({"keyframe": k, "id": node.id, "category": node.category,
                            "edges_on_arrival": [" ".join(w) for w in arrival_edges(frames[k], node.id)]})
    return out


def unseen_arrivals(frames, arrivals: dict) -> tuple[int, int, int]:
    """(transitions after the first keyframe adding more nodes than any training transition of the label,
    nodes added after the first keyframe of a category that never enters the label's training sequences so,
    nodes deleted of a category that no training transition of the label deletes)."""
    big = never = gone = 0
    for k in range(1, len(frames)):
        added = new_nodes(frames, k)
        big += len(added) > arrivals["most_added"]
        never += sum(node.category not in arrivals["entering"] for node in added)
        gone += sum(node.category not in arrivals["leaving"] for node in gone_nodes(frames, k))
    return big, never, gone


def sample_counts(model, labels, specs, arrivals, samples: range) -> dict:
    """Causality (as ``snippet eval``) and the unseen-arrival counts over sample seeds ``samples`` per label."""
    added = uncaused = sequences = with_uncaused = big = never = gone = with_unseen = 0
    where = []
    for index, label in enumerate(labels):
        spec = specs[label]
        for j in samples:
            frames = draw(model, index, label, j)
            report = causality(spec, [frames])
            added += report.added
            uncaused += report.uncaused
            sequences += 1
            with_uncaused += report.uncaused > 0
            b, n, d = unseen_arrivals(frames, arrivals[label])
            big, never, gone, with_unseen = big + b, never + n, gone + d, with_unseen + (b + n > 0)
            if report.uncaused or b or n or d:
                where.append({"label": label, "sample": j, "rng": [0, 1, index, j], "keyframes": len(frames),
                              "uncaused": report.uncaused, "large_arrivals": b, "unseen_category_arrivals": n,
                              "unseen_category_deletions": d})
    return {"sample_seeds": [samples.start, samples.stop - 1], "sequences": sequences, "added_items": added,
            "uncaused_items": uncaused, "uncaused_rate": uncaused / added if added else math.nan,
            "sequences_with_uncaused": with_uncaused,
            "transitions_adding_more_than_training": big, "unseen_category_arrivals": never,
            "sequences_with_unseen_arrivals": with_unseen, "unseen_category_deletions": gone, "where": where}


# -- one draw again, with every decision's probabilities ---------------------------------------------------


def _softmax(x: np.ndarray) -> np.ndarray:
    e = np.exp(x - x.max())
    return e / e.sum()


@contextmanager
def recording(model, sampler: Sampler, log: list):
    """Record every decision ``sampler`` takes (its module, the probabilities, the add-edges module's candidates
    and rule state); the draws are the sampler's own (the same random numbers)."""
    current = {"module": None, "transition": -1}
    net = sampler.model  # the numpy model the sampler scores with (generator.inference)
    saved = {}
    for attribute, name in MODULES.items():
        method = getattr(net, attribute)
        saved[attribute] = method

        def marked(*args, _method=method, _name=name, **kwargs):
            current["module"] = _name
            return _method(*args, **kwargs)
        setattr(net, attribute, marked)
    transition, choose = sampler.transition, sampler._choose

    def counted(*args, **kwargs):
        current["transition"] += 1
        return transition(*args, **kwargs)

    def recorded(scores, invalid):
        index, logp = choose(scores, invalid)
        caller = sys._getframe(1).f_locals
        raw = _softmax(scores.astype(np.float64))
        masked = _softmax(np.where(invalid, -np.inf, scores.astype(np.float64)))
        entry = {"transition": current["transition"], "module": current["module"], "index": index,
                 "stop_barred": bool(invalid[0]), "p_stop_unmasked": float(raw[0]), "p_stop": float(masked[0]),
                 "p_chosen": float(masked[index]), "probabilities": masked}
        if current["module"] == "add edges":
            state = caller.get("state")  # the spec's rules of this module (generator.rules), now
            entry["candidates"] = caller["candidates"]  # the same list through the module
            entry["uncaused"] = [] if state is None else list(state._uncaused())
            entry["nodes"] = dict(caller["g"].nodes)
        log.append(entry)
        return index, logp

    sampler.transition, sampler._choose = counted, recorded
    try:
        yield
    finally:
        for attribute in MODULES:
            delattr(net, attribute)  # the instance attribute set above; the class's method shows again
        del sampler.transition, sampler._choose


def mending(rules, nodes: dict, candidates, item: str) -> list[int]:
    """The add-edges candidates (indices) that would give ``item`` a cause: attach it to a character, or join it
    to a node whose category produces it (the causality metric's two causes)."""
    out = []
    for i, (u, v, c) in enumerate(candidates):
        if item not in (u, v) or u == v:
            continue
        other = v if u == item else u
        attached = any(child == item and nodes[parent] in rules.characters
                       for child, parent, _ in rules.links_of(nodes, (u, v, c)))
        if attached or nodes[item] in rules.produces.get(nodes[other], ()):
            out.append(i)
    return out


def top(probabilities, names, n: int = 5) -> list[list]:
    order = np.argsort(-probabilities, kind="stable")[:n]
    return [[names(i), round(float(probabilities[i]), 6)] for i in order]


def trace(model, label_index: int, label: str, j: int, items: list[dict]) -> dict:
    """Draw sample j again, recording its decisions, and describe the transitions that added ``items``."""
    net = model.inference
    vocabulary = net.vocabulary
    rules = net.rules.get(vocabulary.venue_of(label))
    sampler = Sampler(net, label, np.random.default_rng([0, 1, label_index, j]), restrict=False)
    log: list[dict] = []
    with recording(model, sampler, log):
        result = sampler.sample(20)
    same = list(result.keyframes) == list(draw(model, label_index, label, j))
    frames = result.keyframes
    out = {"label": label, "sample": j, "rng": [0, 1, label_index, j], "same_draw_as_eval": same,
           "keyframes": len(frames), "stopped": result.stopped, "transitions": []}
    categories = vocabulary.node_categories
    for k in range(1, min(item["keyframe"] for item in items)):  # what led there: every earlier deletion
        before = {node.id: node.category for node in frames[k - 1].nodes}
        order = list(before)
        steps = [{"keyframe": k, "deleted": before[order[e["index"] - 1]], "p_chosen": e["p_chosen"],
                  "p_stop": e["p_stop"]} for e in log
                 if e["transition"] == k and e["module"] == "delete nodes" and e["index"] > 0]
        out.setdefault("earlier_node_deletions", []).extend(steps)
    for k in sorted({item["keyframe"] for item in items}):
        decisions = result.decisions[k]
        before = {node.id: node.category for node in frames[k - 1].nodes}
        mine = [entry for entry in log if entry["transition"] == k]
        delete_nodes = [entry for entry in mine if entry["module"] == "delete nodes"]
        add_nodes = [entry for entry in mine if entry["module"] == "add nodes"]
        add_edges = [entry for entry in mine if entry["module"] == "add edges"]
        uncaused = [item["id"] for item in items if item["keyframe"] == k]
        order = list(before)
        deletions = [{"chosen": "STOP" if e["index"] == 0 else before[order[e["index"] - 1]], "p_chosen": e["p_chosen"],
                      "p_stop": e["p_stop"]} for e in delete_nodes]
        node_steps = []
        for entry in add_nodes:
            chosen = "STOP" if entry["index"] == 0 else categories[entry["index"] - 1]
            node_steps.append({"chosen": chosen, "p_chosen": entry["p_chosen"], "p_stop": entry["p_stop"],
                               "top": top(entry["probabilities"],
                                          lambda i: "STOP" if i == 0 else categories[i - 1])})
        edge_steps = []
        for entry in add_edges:
            candidates, nodes = entry["candidates"], entry["nodes"]
            p = entry["probabilities"]
            waiting = [n for n in entry["uncaused"] if n in uncaused]
            causes = sorted({i for n in uncaused for i in mending(rules, nodes, candidates, n)})
            edge_steps.append({
                "chosen": ("STOP" if entry["index"] == 0 else "OTHER" if entry["index"] == 1
                           else " ".join(candidates[entry["index"] - 2])),
                "p_chosen": entry["p_chosen"], "stop_barred": entry["stop_barred"],
                "p_stop_unmasked": entry["p_stop_unmasked"], "items_still_uncaused": len(waiting),
                "p_edges_giving_a_cause": float(sum(p[2 + i] for i in causes)),
                "edges_giving_a_cause": len(causes),
                "top": top(p, lambda i, c=candidates: "STOP" if i == 0 else "OTHER" if i == 1 else " ".join(c[i - 2]),
                           3)})
        chosen_edges = Counter(d.category for d in decisions if isinstance(d, AddEdge))
        graph_size = len(add_edges[0]["nodes"]) if add_edges else len(before)
        out["transitions"].append({
            "keyframe": k, "items": uncaused,
            "nodes_before": dict(Counter(before.values())),
            "deleted_nodes": dict(Counter(before[d.node] for d in decisions if isinstance(d, DeleteNode))),
            "deleted_edges": dict(Counter(d.category for d in decisions if isinstance(d, DeleteEdge))),
            "added_nodes": dict(Counter(d.category for d in decisions if isinstance(d, AddNode))),
            "delete_nodes_steps": deletions, "add_nodes_steps": node_steps,
            "add_edges": {"decisions": len(edge_steps), "budget": edge_budget(graph_size), "nodes": graph_size,
                          "ended_by": ("STOP" if add_edges and add_edges[-1]["index"] == 0 else "budget"),
                          "stop_barred_at_every_step": all(s["stop_barred"] for s in edge_steps),
                          "edges_added": dict(chosen_edges.most_common()),
                          "p_stop_unmasked": summary([s["p_stop_unmasked"] for s in edge_steps]),
                          "p_edges_giving_a_cause": summary([s["p_edges_giving_a_cause"] for s in edge_steps]),
                          "first_steps": edge_steps[:3], "last_steps": edge_steps[-3:]}})
    return out


def summary(values: list[float]) -> dict:
    if not values:
        return {}
    return {"first": values[0], "last": values[-1], "max": max(values), "min": min(values),
            "median": statistics.median(values)}


def side_by_side(models: dict, label_index: int, label: str, j: int, spec, arrivals) -> dict:
    """Every checkpoint's draw of one sample seed: length, items added, without cause, unseen arrivals."""
    out = {}
    for name, model in models.items():
        frames = draw(model, label_index, label, j)
        report = causality(spec, [frames])
        big, never, gone = unseen_arrivals(frames, arrivals)
        out[name] = {"keyframes": len(frames), "added_items": report.added, "uncaused_items": report.uncaused,
                     "most_nodes_added_after_the_first_keyframe": max(
                         (len(new_nodes(frames, k)) for k in range(1, len(frames))), default=0),
                     "large_arrivals": big, "unseen_category_arrivals": never, "unseen_category_deletions": gone}
    return out


# -- teacher forced ------------------------------------------------------------------------------------------


def held_out(model, sequences, arrivals: dict, what: str) -> dict:
    """Per label, over ``sequences`` (one split): the NLL per transition and, in every transition after the first
    keyframe (the data's decisions, summed over the module's steps), the probability the model puts on adding a
    node of a category that never enters the label's training sequences after the first keyframe (under the
    spec's rules, as it samples alone), and on deleting one of a category no training transition of the label
    deletes. The decision order of sequence i: ``default_rng([0, 0, i])``, as ``snippet eval``'s NLL."""
    net = model.model
    vocabulary = net.vocabulary
    captured: dict[str, torch.Tensor] = {}
    add_method, delete_method = net.add_node_scores, net.delete_node_scores

    def add_capture(query):
        captured["add"] = add_method(query)
        return captured["add"]

    def delete_capture(query, h_candidates):
        captured["delete"] = delete_method(query, h_candidates)
        return captured["delete"]
    per_label: dict[str, dict] = {}
    net.add_node_scores, net.delete_node_scores = add_capture, delete_capture
    try:
        with torch.no_grad():
            for i, sequence in enumerate(sequences):
                label = sequence.snippet.label
                batch = encode(vocabulary, [(sequence.snippet.keyframes, label)], np.random.default_rng([0, 0, i]),
                               rules=net.rules)
                nll = transition_nll(net, batch)
                later = batch.transition_k >= 1
                scores = captured["add"]
                if batch.an_barred is not None:
                    scores = scores.masked_fill(batch.an_barred[:, :scores.shape[1], :], -1e9)
                never = torch.tensor([False] + [c not in arrivals[label]["entering"]
                                                for c in vocabulary.node_categories])
                steps = batch.an_targets >= 0
                added = (torch.softmax(scores, -1)[..., never].sum(-1) * steps).sum(-1)
                # delete nodes: the candidates are rows of the first union; padding (-1) is no candidate
                rows = batch.dn_candidates
                kept = torch.tensor([c not in arrivals[label]["leaving"] for c in vocabulary.node_categories])
                gone = torch.zeros_like(rows, dtype=torch.bool)
                gone[rows >= 0] = kept[batch.phase1["categories"][rows[rows >= 0]]]
                invalid = torch.cat([torch.zeros_like(rows[:, :1], dtype=torch.bool), rows < 0], 1)
                p = torch.softmax(captured["delete"].masked_fill(invalid[:, None, :], -1e9), -1)
                gone = torch.cat([torch.zeros_like(gone[:, :1]), gone], 1)
                deleted = ((p * gone[:, None, :]).sum(-1) * (batch.dn_targets >= 0)).sum(-1)
                entry = per_label.setdefault(label, {"nll": 0.0, "transitions": 0, "added": [], "deleted": []})
                entry["nll"] += float(nll.sum())
                entry["transitions"] += int(nll.numel())
                entry["added"].extend(added[later].tolist())
                entry["deleted"].extend(deleted[later].tolist())
    finally:
        del net.add_node_scores, net.delete_node_scores
    out = {}
    for label, entry in sorted(per_label.items()):
        added, deleted = entry["added"], entry["deleted"]
        out[label] = {f"{what}_nll_per_transition": entry["nll"] / entry["transitions"],
                      "transitions_after_the_first": len(added),
                      "p_unseen_category_added_mean": statistics.fmean(added) if added else math.nan,
                      "p_unseen_category_added_max": max(added) if added else math.nan,
                      "p_unseen_category_deleted_mean": statistics.fmean(deleted) if deleted else math.nan,
                      "p_unseen_category_deleted_max": max(deleted) if deleted else math.nan}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=str(ROOT / "data/synthetic.jsonl"))
    parser.add_argument("--models", default=str(ROOT / "data/seeds"), help="the seed study's checkpoints")
    parser.add_argument("--name", default="venues")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument("--samples", type=int, default=20, help="snippet eval's sample seeds per label")
    parser.add_argument("--extra", type=int, default=40, help="further sample seeds per label")
    parser.add_argument("--out", default=str(ROOT / "benchmarks/results/uncaused-seed1.json"))
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    started, wall = time.process_time(), time.perf_counter()
    sequences = read_dataset(args.data)
    parts = split(sequences)
    labels = sorted({s.snippet.label for s in parts["train"]})
    specs, _ = _specs_for(sequences)
    arrivals = training_arrivals(parts["train"])
    models = {}
    for variant in args.variants:
        for seed in args.seeds:
            path = Path(args.models) / f"{args.name}-{variant}-seed{seed}.pt"
            models[f"{variant} seed {seed}"] = load_model(path).alone()
    record: dict = {"data": args.data, "models": {name: str(m.path) for name, m in models.items()},
                    "labels": labels, "samples_per_label": args.samples, "extra_samples_per_label": args.extra}
    record["training_data"] = {
        label: {"transitions_after_the_first_keyframe": a["transitions"],
                "most_nodes_added_in_one_such_transition": a["most_added"],
                "categories_entering_after_the_first_keyframe": dict(a["entering"].most_common()),
                "categories_deleted": dict(a["leaving"].most_common())}
        for label, a in sorted(arrivals.items())}
    vocabulary = next(iter(models.values())).vocabulary
    record["introductions_of"] = {c: sorted(" ".join(w) for w in vocabulary.introductions_of(c))
                                  for c in vocabulary.node_categories}
    runs = {}
    for name, model in models.items():
        print(f"{name}: sampling", file=sys.stderr, flush=True)
        run = {"training_curve": [{"epoch": h["epoch"], "train_nll": h["train_nll"],
                                   "validation_nll": h["validation_nll"]} for h in model.info.get("history", [])],
               "best_validation_nll": model.info.get("best_validation_nll")}
        run["eval_samples"] = sample_counts(model, labels, specs, arrivals, range(args.samples))
        run["extra_samples"] = sample_counts(model, labels, specs, arrivals,
                                             range(args.samples, args.samples + args.extra))
        items = []
        for where in run["eval_samples"]["where"] + run["extra_samples"]["where"]:
            if where["uncaused"]:
                index = labels.index(where["label"])
                frames = draw(model, index, where["label"], where["sample"])
                for item in uncaused_items(specs[where["label"]], frames):
                    ways = arrivals[where["label"]]["ways"].get(item["category"], {})
                    items.append({"label": where["label"], "sample": where["sample"], "rng": where["rng"], **item,
                                  "introductions_of_category": record["introductions_of"][item["category"]],
                                  "training_arrivals_of_category_in_label": dict(ways)})
        run["uncaused"] = items  # on eval's sample seeds (sample < --samples) and on the further ones
        runs[name] = run
    traced = []
    for name, run in runs.items():
        by_sequence: dict[tuple[str, int], list] = {}
        for item in run["uncaused"]:
            by_sequence.setdefault((item["label"], item["sample"]), []).append(item)
        for (label, j), items in sorted(by_sequence.items()):
            index = labels.index(label)
            traced.append({"model": name, **trace(models[name], index, label, j, items),
                           "all_checkpoints_on_this_seed": side_by_side(models, index, label, j, specs[label],
                                                                         arrivals[label])})
    record["traced"] = traced
    for name, model in models.items():
        print(f"{name}: held-out splits", file=sys.stderr, flush=True)
        validation = held_out(model, parts["validation"], arrivals, "validation")
        test = held_out(model, parts["test"], arrivals, "test")
        runs[name]["held_out"] = {label: {"validation": validation.get(label), "test": test.get(label)}
                                  for label in labels}
    record["runs"] = runs
    record["cpu_seconds"] = time.process_time() - started
    record["wall_seconds"] = time.perf_counter() - wall
    record["load_average"] = os.getloadavg()
    Path(args.out).write_text(json.dumps(json_safe(record), indent=2) + "\n")
    for name, run in runs.items():
        e, x = run["eval_samples"], run["extra_samples"]
        print(f"{name}: eval's seeds {e['uncaused_items']}/{e['added_items']} without cause in "
              f"{e['sequences_with_uncaused']} of {e['sequences']} sequences; further seeds {x['uncaused_items']}/"
              f"{x['added_items']} in {x['sequences_with_uncaused']} of {x['sequences']}; unseen arrivals "
              f"{e['sequences_with_unseen_arrivals']} + {x['sequences_with_unseen_arrivals']} sequences")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
