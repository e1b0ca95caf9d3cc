"""Training data for the two example venues of ``examples/venues/`` (issue 14, Measure).

Each venue has one activity, simulated by a small rule-based script with its own seeded generator and
written in the dataset format of ``docs/datasets.md`` (JSON Lines, one sequence per line):

- ``check in and wait`` in the walk-in clinic (``clinic-waiting-room.yaml``): a patient comes in, checks
  in at the desk (talks to the receptionist, gets a clipboard from her or takes it from the desk), fills
  the form in on a waiting chair, may return it or read a magazine, and is called by a nurse and leaves
  with her; zero to two other patients wait on chairs, reading or not, and one of them may be called first.
- ``order a drink`` in the cocktail bar (``cocktail-bar.yaml``): a guest comes in, takes a stool at the
  counter or stands at it, orders from the bartender, who fetches a bottle from the back bar, pours (or
  mixes in the shaker first) and sets the drink on the counter; the guest drinks and may leave; zero to two
  other guests are already at the counter with drinks, and one of them may order a second round.

Usage::

    python examples/venues/make_data.py --venue clinic --sequences 80 --seed 0 -o /tmp/clinic.jsonl
    python examples/venues/make_data.py --venue bar -o /tmp/bar.jsonl

The same arguments give the same bytes. The file is written whole or not at all (a temporary file renamed).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile

CLINIC_LABEL = "check in and wait"
BAR_LABEL = "order a drink"


class Scene:
    """The current keyframe being written: nodes in order of arrival and edges (u, v) -> categories."""

    def __init__(self):
        self.nodes: dict[str, str] = {}
        self.edges: dict[tuple[str, str], list[str]] = {}
        self.keyframes: list[dict] = []

    def add(self, node: str, category: str) -> None:
        self.nodes[node] = category

    def remove(self, node: str) -> None:
        del self.nodes[node]
        self.edges = {pair: cats for pair, cats in self.edges.items() if node not in pair}

    def set(self, u: str, v: str, category: str) -> None:
        cats = self.edges.setdefault((u, v), [])
        if category not in cats:
            cats.append(category)

    def unset(self, u: str, v: str, category: str) -> None:
        cats = self.edges.get((u, v), [])
        if category in cats:
            cats.remove(category)
        if not cats:
            self.edges.pop((u, v), None)

    def clear(self, u: str) -> None:
        """Drop every edge out of u (its status and interactions)."""
        self.edges = {pair: cats for pair, cats in self.edges.items() if pair[0] != u}

    def status(self, u: str, status: str) -> None:
        """Give u exactly one status."""
        self.edges.pop((u, u), None)
        self.set(u, u, status)

    def item_to(self, item: str, parent: str, category: str) -> None:
        """Move an item: nobody else holds it and it is on nothing else."""
        for pair in list(self.edges):
            if pair[1] == item and "hold" in self.edges[pair]:
                self.unset(pair[0], item, "hold")
            if pair[0] == item:
                self.edges.pop(pair)
        if category == "hold":
            self.set(parent, item, "hold")
        else:
            self.set(item, parent, category)

    def frame(self) -> None:
        """Snapshot the scene as one keyframe; an unchanged keyframe is not repeated."""
        keyframe = {
            "nodes": [{"id": node, "category": category} for node, category in self.nodes.items()],
            "edges": [{"source": u, "target": v, "categories": list(cats)}
                      for (u, v), cats in self.edges.items() if cats],
        }
        if not self.keyframes or canonical(self.keyframes[-1]) != canonical(keyframe):
            self.keyframes.append(keyframe)


def canonical(keyframe: dict) -> tuple:
    """A keyframe's graph, independent of the order its nodes and edges were written in."""
    return (sorted((n["id"], n["category"]) for n in keyframe["nodes"]),
            sorted((e["source"], e["target"], tuple(sorted(e["categories"]))) for e in keyframe["edges"]))


# ----------------------------------------------------------------------------------------------- clinic

def clinic_sequence(rng: random.Random) -> list[dict]:
    s = Scene()
    chairs = [f"chair-{i}" for i in range(1, rng.randint(4, 6) + 1)]
    s.add("desk", "reception desk")
    for chair in chairs:
        s.add(chair, "waiting chair")
    s.add("table", "magazine table")
    s.add("rita", "receptionist")
    s.add("board", "clipboard")
    magazines = [f"magazine-{i}" for i in range(1, rng.randint(1, 3) + 1)]
    for magazine in magazines:
        s.add(magazine, "magazine")
        s.item_to(magazine, "table", "above")
    s.item_to("board", "desk", "above")
    s.status("rita", "standing")
    s.set("rita", "desk", "on the side of")

    free = list(chairs)
    rng.shuffle(free)
    waiting = []
    free_magazines = list(magazines)
    for i in range(rng.randint(0, 2)):
        who = f"waiting-{i + 1}"
        chair = free.pop()
        s.add(who, "patient")
        s.set(who, chair, "sit on")
        if free_magazines and rng.random() < 0.5:
            magazine = free_magazines.pop()
            s.item_to(magazine, who, "hold")
            s.set(who, magazine, "look at")
            s.status(who, "reading")
        else:
            s.status(who, "sitting")
        waiting.append((who, chair))
    s.frame()

    def sit(who: str, chair: str, status: str = "sitting") -> None:
        for pair in [p for p in s.edges if p[0] == who and p[1] != who]:
            if "hold" in s.edges[pair]:
                s.edges[pair] = ["hold"]
            else:
                s.edges.pop(pair)
        s.set(who, chair, "sit on")
        s.status(who, status)

    def call(who: str, chair: str) -> None:
        """The nurse comes in, calls a waiting patient, and both go out."""
        s.add("nora", "nurse")
        s.status("nora", "walking")
        s.frame()
        s.status("nora", "standing")
        s.set("nora", who, rng.choice(["call", "talk to"]))
        if rng.random() < 0.5:
            s.set("nora", who, "look at")
        if rng.random() < 0.6:
            s.set(who, "nora", "look at")
        s.frame()
        held = [v for (u, v), cats in s.edges.items() if u == who and "hold" in cats]
        for magazine in held:                      # the magazine goes back on the table on the way
            if s.nodes[magazine] == "magazine":
                s.item_to(magazine, "table", "above")
        s.clear(who)
        s.status(who, "standing")
        s.set(who, "nora", "talk to")
        s.frame()
        s.clear(who)
        s.clear("nora")
        s.status(who, "walking")
        s.status("nora", "walking")
        s.frame()
        s.remove(who)
        s.remove("nora")
        s.frame()

    # an earlier patient may be called before the new one is done
    early_call = waiting and rng.random() < 0.35
    called_first = rng.randrange(len(waiting)) if early_call else None

    # the patient arrives and checks in
    s.add("pat", "patient")
    s.status("pat", "walking")
    s.frame()
    s.status("pat", "standing")
    s.set("pat", "desk", "on the side of")
    if rng.random() < 0.5:
        s.set("pat", "rita", "talk to")
        s.set("rita", "pat", "talk to")
    else:
        s.set("rita", "pat", "talk to")
        s.set("pat", "rita", "look at")
    s.frame()
    s.unset("rita", "pat", "talk to")
    s.unset("pat", "rita", "look at")
    s.unset("pat", "rita", "talk to")
    if rng.random() < 0.5:                          # she hands the clipboard over
        s.item_to("board", "rita", "hold")
        s.set("pat", "rita", "look at")
        s.frame()
        s.item_to("board", "pat", "hold")
        s.set("rita", "pat", "look at")
        s.frame()
        s.unset("rita", "pat", "look at")
    else:                                          # or points to it and the patient takes it
        s.set("pat", "board", "look at")
        s.frame()
        s.item_to("board", "pat", "hold")
        s.frame()
    s.unset("pat", "board", "look at")
    s.unset("pat", "rita", "look at")

    if called_first is not None and rng.random() < 0.5:
        call(*waiting.pop(called_first))
        called_first = None

    # to a chair with the form
    chair = free.pop()
    s.clear("pat")
    s.set("pat", "board", "hold")
    s.status("pat", "walking")
    s.frame()
    sit("pat", chair, "writing")
    s.set("pat", "board", "look at")
    s.frame()

    if called_first is not None:
        call(*waiting.pop(called_first))

    ending = rng.random()
    if ending < 0.45:                               # returns the form at the desk and sits again
        s.clear("pat")
        s.set("pat", "board", "hold")
        s.status("pat", "walking")
        s.frame()
        s.status("pat", "standing")
        s.set("pat", "desk", "on the side of")
        if rng.random() < 0.5:
            s.set("rita", "pat", "talk to")
        s.frame()
        s.item_to("board", "desk", "above")
        s.unset("rita", "pat", "talk to")
        s.frame()
        s.clear("pat")
        s.status("pat", "walking")
        s.frame()
        sit("pat", chair)
        s.frame()
    elif ending < 0.75 and free_magazines:          # reads a magazine from the table
        magazine = free_magazines.pop()
        s.clear("pat")
        s.set("pat", "board", "hold")
        s.status("pat", "walking")
        s.frame()
        s.status("pat", "standing")
        s.set("pat", "table", "on the side of")
        s.frame()
        s.item_to(magazine, "pat", "hold")
        s.set("pat", magazine, "look at")
        s.frame()
        s.clear("pat")
        s.set("pat", "board", "hold")
        s.set("pat", magazine, "hold")
        s.status("pat", "walking")
        s.frame()
        sit("pat", chair, "reading")
        s.set("pat", magazine, "look at")
        s.frame()
    else:                                           # just waits
        sit("pat", chair)
        s.frame()

    if rng.random() < 0.8:
        # the form, if still in hand, is left on the chair's patient until called; it goes back to the desk
        held = [v for (u, v), cats in s.edges.items() if u == "pat" and "hold" in cats]
        if "board" in held and rng.random() < 0.5:
            s.clear("pat")
            s.set("pat", "board", "hold")
            s.status("pat", "walking")
            s.frame()
            s.status("pat", "standing")
            s.set("pat", "desk", "on the side of")
            s.frame()
            s.item_to("board", "desk", "above")
            s.frame()
            s.clear("pat")
            s.status("pat", "walking")
            s.frame()
            sit("pat", chair)
            s.frame()
        call("pat", chair)
    return s.keyframes


# ----------------------------------------------------------------------------------------------- bar

def bar_sequence(rng: random.Random) -> list[dict]:
    s = Scene()
    stools = [f"stool-{i}" for i in range(1, rng.randint(3, 5) + 1)]
    s.add("back bar", "back bar")
    s.add("counter", "bar counter")
    for stool in stools:
        s.add(stool, "bar stool")
    s.add("ben", "bartender")
    bottles = [f"bottle-{i}" for i in range(1, rng.randint(2, 3) + 1)]
    glasses = [f"glass-{i}" for i in range(1, rng.randint(2, 3) + 1)]
    for item in bottles + glasses + ["shaker"]:
        s.add(item, {"bottle": "bottle", "glass": "cocktail glass", "shaker": "shaker"}[item.split("-")[0]])
        s.item_to(item, "back bar", "above")
    s.status("ben", "standing")
    s.set("ben", rng.choice(["counter", "back bar"]), "on the side of")

    free = list(stools)
    rng.shuffle(free)
    others = []
    for i in range(rng.randint(0, 2)):
        who = f"regular-{i + 1}"
        stool = free.pop()
        s.add(who, "guest")
        glass = f"drink-{i + 1}"
        s.add(glass, "cocktail glass")
        s.set(who, stool, "sit on")
        s.set(who, "counter", "on the side of")
        if rng.random() < 0.5:
            s.item_to(glass, who, "hold")
            s.status(who, "drinking")
        else:
            s.item_to(glass, "counter", "above")
            s.status(who, "sitting")
        others.append(who)
    s.frame()

    def make_drink(guest: str, glass: str) -> None:
        """The bartender takes an order, fetches a bottle, mixes or pours, and serves the drink."""
        bottle = rng.choice([b for b in bottles if "above" in s.edges.get((b, "back bar"), [])] or bottles)
        s.clear("ben")
        s.status("ben", "standing")
        s.set("ben", "counter", "on the side of")
        s.set("ben", guest, "talk to")
        s.set(guest, "ben", "talk to")
        s.frame()
        s.unset(guest, "ben", "talk to")
        s.clear("ben")
        s.status("ben", "walking")
        s.frame()
        s.status("ben", "standing")
        s.set("ben", "back bar", "on the side of")
        s.set("ben", bottle, "look at")
        s.frame()
        s.item_to(bottle, "ben", "hold")
        shake = rng.random() < 0.45
        if shake:                                   # mixes in the shaker at the back bar
            s.item_to("shaker", "ben", "hold")
            s.unset("ben", bottle, "look at")
            s.status("ben", "pouring")
            s.frame()
            s.item_to(bottle, "back bar", "above")
            s.item_to(glass, "ben", "hold")
            s.status("ben", "shaking")
            s.frame()
            carried = ["shaker", glass]
        else:
            s.item_to(glass, "ben", "hold")
            s.frame()
            carried = [bottle, glass]
        s.clear("ben")
        for item in carried:
            s.set("ben", item, "hold")
        s.status("ben", "walking")
        s.frame()
        s.clear("ben")
        s.set("ben", carried[0], "hold")
        s.set("ben", "counter", "on the side of")
        s.item_to(glass, "counter", "above")
        s.status("ben", "pouring")
        s.set("ben", glass, "look at")
        s.frame()
        s.item_to(carried[0], "counter", "above")
        s.clear("ben")
        s.status("ben", "standing")
        s.set("ben", "counter", "on the side of")
        s.set("ben", guest, "serve")
        if rng.random() < 0.5:
            s.set("ben", guest, "talk to")
        s.set(guest, glass, "look at")
        s.frame()
        s.unset(guest, glass, "look at")
        s.item_to(glass, guest, "hold")
        s.status(guest, "drinking")
        s.clear("ben")
        s.status("ben", "standing")
        s.set("ben", "counter", "on the side of")
        s.frame()
        if not shake and rng.random() < 0.6:         # the bottle goes back to the back bar
            s.item_to(bottle, "ben", "hold")
            s.frame()
            s.clear("ben")
            s.set("ben", bottle, "hold")
            s.status("ben", "walking")
            s.frame()
            s.status("ben", "standing")
            s.set("ben", "back bar", "on the side of")
            s.item_to(bottle, "back bar", "above")
            s.frame()

    # the guest comes in and takes a place at the counter
    s.add("gina", "guest")
    s.status("gina", "walking")
    s.frame()
    stool = None
    if free and rng.random() < 0.75:
        stool = free.pop()
        s.status("gina", "sitting")
        s.set("gina", stool, "sit on")
    else:
        s.status("gina", "standing")
    s.set("gina", "counter", "on the side of")
    s.frame()

    glass = next(g for g in glasses)
    make_drink("gina", glass)
    if stool is None:                              # a standing guest may sit down with the drink
        if free and rng.random() < 0.5:
            stool = free.pop()
            s.status("gina", "walking")
            s.unset("gina", "counter", "on the side of")
            s.frame()
            s.set("gina", stool, "sit on")
            s.set("gina", "counter", "on the side of")
            s.status("gina", "drinking")
            s.frame()

    if others and rng.random() < 0.4:              # a second round for a regular
        regular = rng.choice(others)
        number = regular.split("-")[1]
        old = f"drink-{number}"
        s.item_to(old, "counter", "above")
        s.status(regular, "sitting")
        s.frame()
        make_drink(regular, glasses[1])
    if rng.random() < 0.5:
        s.set("gina", "ben", "talk to")
        s.frame()
        s.unset("gina", "ben", "talk to")
    if rng.random() < 0.45:                        # she finishes and leaves the glass on the counter
        s.item_to(glass, "counter", "above")
        s.status("gina", "sitting" if stool else "standing")
        s.frame()
        s.clear("gina")
        s.status("gina", "walking")
        s.frame()
        s.remove("gina")
        s.frame()
    return s.keyframes


VENUES = {
    "clinic": ("walk-in clinic", CLINIC_LABEL, clinic_sequence),
    "bar": ("cocktail bar", BAR_LABEL, bar_sequence),
}


def split_of(index: int, count: int) -> str:
    """About 80 / 10 / 10, with at least one validation and one test sequence."""
    n_test = max(1, count // 10)
    n_validation = max(1, count // 10)
    if index < n_test:
        return "test"
    if index < n_test + n_validation:
        return "validation"
    return "train"


def dataset_lines(venue: str, sequences: int, seed: int) -> list[str]:
    """The dataset of one venue as JSON lines (``docs/datasets.md``)."""
    name, label, script = VENUES[venue]
    lines = []
    for index in range(sequences):
        rng = random.Random(f"{venue}/{seed}/{index}")
        record = {
            "format": "activity-snippets/dataset",
            "version": 1,
            "label": label,
            "venue": name,
            "source": "synthetic (examples/venues/make_data.py)",
            "split": split_of(index, sequences),
            "id": f"{label.replace(' ', '-')}/{index}",
            "keyframes": script(rng),
        }
        lines.append(json.dumps(record, separators=(",", ":")))
    return lines


def write_whole(path: str, lines: list[str]) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    handle, temporary = tempfile.mkstemp(dir=folder, prefix=".make_data-")
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as out:
            out.write("\n".join(lines) + "\n")
        os.replace(temporary, path)
    except BaseException:
        os.unlink(temporary)
        raise


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--venue", choices=sorted(VENUES), required=True)
    parser.add_argument("--sequences", type=int, default=120, help="sequences (default 120)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("-o", "--output", required=True)
    args = parser.parse_args(argv)
    if args.sequences < 3:
        parser.error("--sequences must be at least 3 (one each for train, validation and test)")
    lines = dataset_lines(args.venue, args.sequences, args.seed)
    write_whole(args.output, lines)
    print(f"{args.output}: {len(lines)} sequences of '{VENUES[args.venue][1]}' in '{VENUES[args.venue][0]}'")
    return 0


if __name__ == "__main__":
    sys.exit(main())
