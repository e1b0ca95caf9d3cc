"""A dinner service of any size, for the scaling benchmark (`make bench-scale`) and profiling.

``dinner_service(tables, keyframes)`` is one restaurant snippet: ``tables`` tables, each with three chairs and
three seated customers for the whole snippet and one waiter of its own, over ``keyframes`` keyframes written as
``benchmarks/bench_plausibility.py`` writes its crowded scenes (``KeyframeDescription.build`` from node and
edge tuples). In every keyframe the customers sit on their chairs at their table's side and one pair of them
talks; each waiter goes round a five-keyframe cycle (walking in, taking an order at the table, carrying a
plate, standing with it at the table, putting it down), so that one table's two plates arrive one at a time and
stay on the table for the rest of the snippet; after them it stands at the table talking to a customer. Ten
instances a table, as in the issue's measurements (8 tables: 80 instances). The tables share nobody: each waiter
serves its own.

``dinner_spec(tables, folder)`` writes the restaurant spec with a room big enough for the tables (a 3 m by
3 m cell each on a grid, at least the restaurant's own 8 m by 6 m) and loads it: the same venue, only the
floor grows, so that a table's neighbours are as near at every size.
"""

from __future__ import annotations

import math
from pathlib import Path

from dsl.spec import Spec, load_spec
from snippet.model import KeyframeDescription, Snippet
from snippet.resources import shipped_spec

SEATS = 3
PLATES = 2  # plates a waiter brings, to the first customers; then it stands by and talks
CYCLE = 5  # keyframes of one waiter's round: walk in, order, carry, stand with the plate, put it down
CELL = 3.0  # metres of floor per table, each way


def room_size(tables: int) -> tuple[float, float]:
    """The floor (x, y extent in metres) for ``tables`` tables: a grid of 3 m cells, at least 8 m by 6 m.

    >>> room_size(1), room_size(8), room_size(10)
    ((8.0, 6.0), (12.0, 6.0), (12.0, 9.0))
    """
    columns = math.ceil(math.sqrt(tables * 4 / 3))
    rows = math.ceil(tables / columns)
    return max(CELL * columns, 8.0), max(CELL * rows, 6.0)


def dinner_spec(tables: int, folder: str | Path) -> Spec:
    """The restaurant spec with the floor :func:`room_size` gives, written into ``folder`` and loaded."""
    x, y = room_size(tables)
    base = Path(shipped_spec("restaurant")).resolve()
    path = Path(folder) / f"restaurant-{tables}-tables.yaml"
    path.write_text("format: activity-snippets/spec\nversion: 1\nvenue: restaurant\n"
                    f"extends: {base}\nroom: {{size: [{x}, {y}], center: table, doors: [{{at: [0.0, {-y / 2}], "
                    "width: 1.0}]}\n", encoding="utf-8")
    return load_spec(path)


def dinner_service(tables: int, keyframes: int) -> Snippet:
    """``tables`` tables of three seated customers and a waiter each, over ``keyframes`` keyframes (see the
    module's docstring).

    >>> snippet = dinner_service(2, 6)
    >>> len(snippet.keyframes), len(snippet.keyframes[0].nodes), len(snippet.keyframes[5].nodes)
    (6, 17, 19)
    """
    if tables < 1 or keyframes < 1:
        raise ValueError(f"a dinner service has at least one table and one keyframe, not {tables} and {keyframes}")
    frames = []
    for k in range(keyframes):
        nodes, edges = [], []
        for t in range(1, tables + 1):
            table = f"table{t}"
            nodes.append((table, "table"))
            for i in range(1, SEATS + 1):
                chair, customer = f"chair{t}.{i}", f"customer{t}.{i}"
                nodes += [(chair, "chair"), (customer, "customer")]
                edges += [(customer, chair, "sit on"), (customer, customer, "sitting"),
                          (customer, table, "on the side of")]
            talker = (k + t) % SEATS + 1  # one pair of neighbours talks, a different pair each keyframe
            edges.append((f"customer{t}.{talker}", f"customer{t}.{talker % SEATS + 1}", "talk to"))
            # the waiter's round, offset per table so that the tables are at different steps of it
            waiter = f"waiter{t}"
            nodes.append((waiter, "waiter"))
            step, served = (k + t) % CYCLE, (k + t) // CYCLE  # plates put down before this round
            plate = f"plate{t}.{served % SEATS + 1}"
            for p in range(min(served, PLATES)):  # served plates stay on the table, by their customers
                nodes.append((f"plate{t}.{p + 1}", "plate"))
                edges += [(f"plate{t}.{p + 1}", table, "above"),
                          (f"plate{t}.{p + 1}", f"customer{t}.{p + 1}", "belong")]
            if step == 0:
                edges.append((waiter, waiter, "walking"))
            elif step == 1:
                edges += [(waiter, waiter, "standing"), (waiter, table, "on the side of"),
                          (waiter, f"customer{t}.{served % SEATS + 1}", "talk to")]
            elif served < PLATES:
                nodes.append((plate, "plate"))
                if step == 2:
                    edges += [(waiter, waiter, "walking"), (waiter, plate, "hold")]
                elif step == 3:
                    edges += [(waiter, waiter, "standing"), (waiter, plate, "hold"), (waiter, table, "on the side of")]
                else:  # put down, by its customer
                    edges += [(waiter, waiter, "standing"), (waiter, table, "on the side of"), (plate, table, "above"),
                              (plate, f"customer{t}.{served % SEATS + 1}", "belong")]
            else:  # every plate served: the waiter stands by and talks to a customer
                edges += [(waiter, waiter, "standing"), (waiter, table, "on the side of"),
                          (waiter, f"customer{t}.{served % SEATS + 1}", "talk to")]
        frames.append(KeyframeDescription.build(nodes, edges))
    return Snippet("serve food", "restaurant", tuple(frames))
