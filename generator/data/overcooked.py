"""Real human–human Overcooked play as activity snippets: ``snippet data overcooked -o FILE``.

The trials are the ones that ship inside the ``overcooked-ai`` 1.1.0 package (MIT licence):
``overcooked_ai_py/data/human_data/clean_{train,test}_trials.pickle``, one pandas DataFrame each, one row per
game step. A trial is one (``workerid_num``, ``layout_name``) pair, its rows ordered by ``cur_gameloop``;
each row's ``state`` (a Python literal, a JSON string or a dict) holds both chefs' positions, orientations and
held objects, and the objects on counters and in pots; ``layout`` is the grid (``X`` counter, ``P`` pot,
``O``/``T`` onion/tomato dispenser, ``D`` dish dispenser, ``S`` serving window).

Reading without the package's own code. ``overcooked_ai_py/__init__`` imports ``gym``, so the files are found
with :func:`importlib.util.find_spec` (which locates a top-level package without running it), and unpickled by
:class:`TrialsUnpickler`: ``pandas.read_pickle`` would run whatever a pickle names, while a trials table needs
only a dozen pandas and numpy constructors, so any other name is refused with a clear message. The files
reference no overcooked class: their columns are plain strings, numbers and booleans.

Conversion (section 5.4's treatment of MOMA, applied to game states):

- A keyframe is taken at every *interaction event*: a chef picks up or puts down an onion, a dish or a soup,
  an ingredient goes into a pot, the pot starts cooking (the third onion), the soup is ready (cook time 20,
  the game's), a chef plates the soup, a chef delivers it. Steps in which only positions or the cook timer
  change make no keyframe.
- Nodes: the two chefs (``chef1`` is player 0), the items that exist (onions, tomatoes, dishes, soups), and the
  fixtures that take part in the snippet (present in all its keyframes, as furniture stays). Items keep their
  identity while they move: an onion taken from a dispenser is the one put on a counter, taken again and put
  into the pot.
- Edges (specs/kitchen.yaml's vocabulary): ``hold`` (chef → item; a plated soup is a held dish with the soup
  ``inside`` it), ``above`` (an item on a counter, a delivered dish on the serving window), ``inside`` (an
  ingredient or a ready soup in a pot, a soup in its dish), ``on the side of`` and ``look at`` (a chef and the
  fixture it faces; ``look at`` the other chef when facing them), ``in contact with`` (the chef that acted and
  the fixture it acted on, in that event's keyframe), ``next to`` (chefs on neighbouring tiles); statuses
  ``walking`` / ``standing`` (the chef moved in the step before the keyframe, or not), ``cooking`` (a pot
  whose soup cooks), ``ready`` (a soup done and waiting in its pot).
- Segmentation: one snippet per delivered dish, its whole causal history (:func:`dish_history`): the soup is
  followed back to the pot it cooked in and the ingredients that went into it; the snippet runs from the first
  of them going into the pot to the delivery, and its keyframes are the events in which one of the dish's items
  (its ingredients, the soup, the dish) moves, whichever chef moves it. Its keyframes show those items only:
  dishes cooked at the same time are each their own snippet, so histories overlap in time and none is cut
  short by another's delivery. Every delivery of every trial is one snippet (the trials' ``reward`` column
  counts 5 per delivered soup; the last row's ``next_state`` is read too, as a game's last delivery can be in
  it). Labelled by the recipe, ``cook onion soup`` for three onions (the only recipe in these layouts).
  Consecutive keyframes with the same structure are dropped (section 5.4). Ids are renumbered per snippet in
  order of appearance.
- Splits: the package's own. Test trials give ``test``; train trials give ``train`` and, for a tenth of them
  (4 of 39) chosen by a seeded hash of the trial, ``validation`` (every snippet of a trial in one split).
"""

from __future__ import annotations

import ast
import importlib.util
import json
import pickle
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from generator.dataset import Sequence, drop_repeats, split_exactly
from generator.errors import MissingPackageError, SourceError
from snippet import guard
from snippet.model import Edge, KeyframeDescription, Node, Snippet

PACKAGE = "overcooked_ai_py"
DISTRIBUTION = "overcooked-ai==1.1.0"
MAX_STATE_CHARS = 100_000  # one state string; the human trials' longest is a few thousand
TRIAL_FILES = {"train": "clean_train_trials.pickle", "test": "clean_test_trials.pickle"}
REQUIRED_COLUMNS = ("state", "layout", "layout_name", "workerid_num", "cur_gameloop")
SOURCE = "overcooked-human"
VENUE = "kitchen"
VALIDATION_SHARE = 0.1  # of the package's train trials
COOK_TIME = 20  # steps a full pot cooks before the soup is ready (the 2019 study's game setting)
SOUP_SIZE = 3  # ingredients that fill a pot and start it cooking

# grid letters -> specs/kitchen.yaml node categories
FIXTURES = {"X": "counter", "P": "pot", "O": "onion dispenser", "T": "tomato dispenser", "D": "dish dispenser",
            "S": "serving window"}
INGREDIENTS = ("onion", "tomato")
HELD_KINDS = (*INGREDIENTS, "dish", "soup")


# -- reading the pickles ---------------------------------------------------------------------------------

# Every global a pickled trials DataFrame needs: pandas frame/index/block constructors and numpy arrays.
_ALLOWED_GLOBALS = {
    ("pandas.core.frame", "DataFrame"), ("pandas.core.series", "Series"),
    ("pandas.core.internals.managers", "BlockManager"), ("pandas.core.internals.managers", "SingleBlockManager"),
    ("pandas._libs.internals", "_unpickle_block"), ("pandas.core.internals.blocks", "new_block"),
    ("pandas.core.indexes.base", "_new_Index"), ("pandas.core.indexes.base", "Index"),
    ("pandas.core.indexes.range", "RangeIndex"),
    ("pandas._libs.arrays", "__pyx_unpickle_NDArrayBacked"), ("pandas.arrays", "StringArray"),
    ("pandas.core.arrays.string_", "StringArray"), ("pandas.core.arrays.string_", "StringDtype"),
    ("pandas", "StringDtype"), ("pandas.core.arrays.string_", "ArrowStringArray"),
    ("pandas", "DataFrame"), ("pandas", "Series"), ("pandas", "Index"), ("pandas", "RangeIndex"),
    ("numpy._core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "scalar"),
    ("numpy._core.numeric", "_frombuffer"),
    ("numpy", "ndarray"), ("numpy", "dtype"), ("builtins", "slice"),
}
# names older pandas and numpy wrote, and where the installed versions keep them
_RENAMED = {
    ("pandas.core.indexes.numeric", "Int64Index"): ("pandas.core.indexes.base", "Index"),
    ("pandas.core.indexes.numeric", "UInt64Index"): ("pandas.core.indexes.base", "Index"),
    ("pandas.core.indexes.numeric", "Float64Index"): ("pandas.core.indexes.base", "Index"),
    ("pandas.core.internals.blocks", "new_block"): ("pandas._libs.internals", "_unpickle_block"),
    ("numpy.core.multiarray", "_reconstruct"): ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"): ("numpy._core.multiarray", "scalar"),
    ("numpy.core.numeric", "_frombuffer"): ("numpy._core.numeric", "_frombuffer"),
}


class TrialsUnpickler(pickle.Unpickler):
    """Unpickles a pandas DataFrame of plain values and refuses any other global (no code from the file runs)."""

    def find_class(self, module, name):
        module, name = _RENAMED.get((module, name), (module, name))
        if (module, name) not in _ALLOWED_GLOBALS:
            raise SourceError(f"refers to {module}.{name}, which an overcooked-ai trials table never does")
        return super().find_class(module, name)


def _require_pandas():
    try:  # an optional package (the `data` extra), and a heavy one: only the converter needs it
        import pandas
    except ImportError:
        raise MissingPackageError("pandas is not installed: run `make install` (or pip install "
                                  "'activity-snippets[data]')") from None
    return pandas


def package_trials_dir() -> Path:
    """The installed package's ``human_data`` folder, found without importing the package (it imports gym)."""
    spec = importlib.util.find_spec(PACKAGE)
    if spec is None or not spec.submodule_search_locations:
        raise MissingPackageError(f"the {DISTRIBUTION} package is not installed: run `make install` (or "
                                  f"pip install --no-deps {DISTRIBUTION}), or give the folder of the trial pickles")
    return Path(next(iter(spec.submodule_search_locations))) / "data" / "human_data"


def trial_files(directory: str | Path | None = None) -> dict[str, Path]:
    """``{"train": path, "test": path}`` in ``directory`` (default: the installed package's)."""
    folder = Path(directory) if directory is not None else package_trials_dir()
    if not folder.is_dir():
        raise SourceError(f"{folder}: no such folder")
    files = {split: folder / name for split, name in TRIAL_FILES.items()}
    missing = [p.name for p in files.values() if not p.is_file()]
    if missing:
        raise SourceError(f"{folder}: no {' and no '.join(missing)} (the human_data files of {DISTRIBUTION})")
    return files


def load_trials_table(path: str | Path):
    """The DataFrame of one pickle, checked to be a trials table."""
    pandas = _require_pandas()
    path = Path(path)
    guard.regular_file(path, SourceError, limit=guard.MAX_DATA_BYTES)  # no device, no FIFO, a bounded size
    try:
        with path.open("rb") as handle:
            table = TrialsUnpickler(handle).load()
    except SourceError as error:
        raise SourceError(f"{path}: not an overcooked-ai trials pickle: it {error}") from None
    except OSError as error:
        raise SourceError(f"{path}: cannot read: {error.strerror or error}") from None
    except Exception as error:  # a corrupt pickle raises anything from UnpicklingError to ValueError
        raise SourceError(f"{path}: not a readable pickle ({type(error).__name__}: {error})") from None
    if not isinstance(table, pandas.DataFrame):
        raise SourceError(f"{path}: holds a {type(table).__name__}, not an overcooked-ai trials DataFrame")
    missing = [c for c in REQUIRED_COLUMNS if c not in table.columns]
    if missing:
        raise SourceError(f"{path}: not an overcooked-ai trials table: no column {', '.join(map(repr, missing))}")
    return table


# -- trials and states -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Trial:
    """One game: a worker on a layout, its states in step order."""

    key: str  # "<pickle>/<layout>/worker<id>", unique across both pickles
    layout_name: str
    layout: tuple[str, ...]
    states: tuple[Mapping, ...]


def trials_of(table, name: str, where: str, limit: int | None = None) -> list[Trial]:
    """The trials of one table in a stable order (layout, worker); ``limit`` keeps the first few."""
    out = []
    groups = table.groupby(["layout_name", "workerid_num"], sort=True)
    for (layout_name, worker), rows in groups:
        if limit is not None and len(out) >= limit:
            break
        rows = rows.sort_values("cur_gameloop", kind="stable")
        key = f"{name}/{layout_name}/worker{worker}"
        layout = _parse_layout(rows["layout"].iloc[0], f"{where}: trial {key}")
        texts = list(rows["state"])
        if "next_state" in rows.columns and isinstance(rows["next_state"].iloc[-1], str | dict):
            # a row's reward is earned in the step to its next state: the last row's next state can hold a
            # delivery (the last dish of a game) that no row's state shows
            texts.append(rows["next_state"].iloc[-1])
        states = tuple(parse_state(text, f"{where}: trial {key}, step {step}") for step, text in enumerate(texts))
        out.append(Trial(key, str(layout_name), layout, states))
    return out


def _literal(text, where: str):
    if not isinstance(text, str):
        return text
    if len(text) > MAX_STATE_CHARS:
        raise SourceError(f"{where}: a state of {len(text):,} characters (at most {MAX_STATE_CHARS:,})")
    try:
        return json.loads(text)
    except ValueError:
        pass
    except RecursionError:
        raise SourceError(f"{where}: nested too deeply to be a state") from None
    try:  # the 2019 files hold Python literals ('False', single quotes): parsed, never evaluated
        return ast.literal_eval(text)
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        raise SourceError(f"{where}: not a JSON or Python literal: {text[:60]!r}") from None


def _parse_layout(text, where: str) -> tuple[str, ...]:
    grid = _literal(text, where)
    if not (isinstance(grid, list | tuple) and grid and all(isinstance(row, str) for row in grid)):
        raise SourceError(f"{where}: layout is not a list of grid rows")
    return tuple(grid)


def parse_state(text, where: str) -> dict:
    """A state as plain data: ``players`` (two, with ``position``, ``orientation``, optional ``held_object``)
    and ``objects`` (a mapping or list of objects with ``name``, ``position`` and, for soups, ``state``)."""
    state = _literal(text, where)
    if not isinstance(state, dict) or not isinstance(state.get("players"), list) or len(state["players"]) != 2:
        raise SourceError(f"{where}: state has no list of two players")
    objects = state.get("objects", {})
    objects = list(objects.values()) if isinstance(objects, dict) else objects
    if not isinstance(objects, list | tuple):
        raise SourceError(f"{where}: objects is not a list or mapping of objects")
    held = [p.get("held_object") or {} for p in state["players"] if isinstance(p, dict)]
    for item in (*objects, *(h for h in held if h)):  # every object, and what is held (nothing is None)
        if not isinstance(item, dict) or item.get("name") not in HELD_KINDS:
            raise SourceError(f"{where}: unknown object {str(item)[:80]}")
    for player in state["players"]:
        if not (isinstance(player, dict) and _is_cell(player.get("position"))
                and _is_cell(player.get("orientation"))):
            raise SourceError(f"{where}: a player has no position and orientation")
    for item in objects:
        if not _is_cell(item.get("position")):
            raise SourceError(f"{where}: object {item!r} has no position")
        if item["name"] == "soup":
            _soup_state(item, where)
    return {"players": state["players"], "objects": objects}


def _is_cell(value) -> bool:
    return isinstance(value, list | tuple) and len(value) == 2 and all(isinstance(v, int) for v in value)


def _soup_state(item: dict, where: str) -> tuple[str, int, int]:
    """``(ingredient, count, cook time)`` of a soup object (the 1.1.0 state format)."""
    value = item.get("state")
    if not (isinstance(value, list | tuple) and len(value) == 3 and value[0] in INGREDIENTS
            and isinstance(value[1], int) and isinstance(value[2], int)):
        raise SourceError(f"{where}: soup state {value!r} is not [ingredient, count, cook time]")
    return value[0], value[1], value[2]


# -- events ----------------------------------------------------------------------------------------------


@dataclass
class _Item:
    id: str
    category: str


@dataclass
class _World:
    """The symbolic kitchen: who holds what, what lies on each tile, with item identities."""

    held: list[list[_Item]]  # per chef: [], [onion], [dish], [dish, soup]
    tiles: dict[tuple[int, int], list[_Item]] = field(default_factory=dict)  # counter items, pot contents
    pots: dict[tuple[int, int], tuple[str, int, str]] = field(default_factory=dict)  # (ingredient, count, phase)


@dataclass(frozen=True)
class Event:
    """A keyframe of the trial: the step, its state, who acted on which tile, and any delivery."""

    step: int
    state: Mapping
    world: tuple  # (held, tiles, pot_phase), copied
    acted: tuple[tuple[int, tuple[int, int]], ...]  # (chef index, tile) pairs
    delivered: tuple[tuple[int, tuple[int, int], tuple[_Item, ...]], ...]  # (chef, serving tile, items)
    recipe: str | None  # ingredient of the delivered soup


def _signature(state: Mapping, fixtures: Mapping) -> tuple:
    """What an event changes: held kinds and tile contents (a pot's phase, not its timer)."""
    held = tuple((p.get("held_object") or {}).get("name") for p in state["players"])
    tiles = []
    for item in state["objects"]:
        cell = tuple(item["position"])
        if item["name"] == "soup" and fixtures.get(cell) == "pot":
            ingredient, count, time = _soup_state(item, "")
            tiles.append((cell, ingredient, count, _phase(count, time)))
        else:
            tiles.append((cell, item["name"]))
    return held, tuple(sorted(tiles))


def _phase(count: int, time: int) -> str:
    if count < SOUP_SIZE:
        return "filling"
    return "ready" if time >= COOK_TIME else "cooking"


def _facing(player: Mapping) -> tuple[int, int]:
    (x, y), (dx, dy) = player["position"], player["orientation"]
    return x + dx, y + dy


def grid_fixtures(layout: Iterable[str]) -> dict[tuple[int, int], str]:
    """``{(x, y): category}`` of every fixture; ``layout[y][x]`` is the tile at ``(x, y)``."""
    return {(x, y): FIXTURES[letter] for y, row in enumerate(layout) for x, letter in enumerate(row)
            if letter in FIXTURES}


def trial_events(trial: Trial) -> list[Event]:
    """The interaction events of one trial, with item identities tracked across steps."""
    fixtures = grid_fixtures(trial.layout)
    counter = {"n": 0}

    def new(category: str) -> _Item:
        counter["n"] += 1
        return _Item(f"{category}#{counter['n']}", category)

    world = _World(held=[[], []])
    _sync(world, trial.states[0], fixtures, new, None)
    events = []
    previous = trial.states[0]
    previous_signature = _signature(previous, fixtures)
    for step, state in enumerate(trial.states[1:], start=1):
        signature = _signature(state, fixtures)
        if signature != previous_signature:
            acted, delivered, recipe = _sync(world, state, fixtures, new, previous)
            events.append(Event(step, state, _copy(world), tuple(acted), tuple(delivered), recipe))
        previous, previous_signature = state, signature
    return events


def _copy(world: _World) -> tuple:
    return ([list(h) for h in world.held], {c: list(items) for c, items in world.tiles.items()},
            {c: pot[2] for c, pot in world.pots.items()})


def _held_kind(player: Mapping) -> str | None:
    return (player.get("held_object") or {}).get("name")


def _sync(world: _World, state: Mapping, fixtures: Mapping, new, previous: Mapping | None):
    """Bring ``world`` to ``state``, moving item identities along the chefs' interactions.

    Returns the chefs that acted (with the tile they acted on), the deliveries and the delivered recipe.
    """
    acted: list[tuple[int, tuple[int, int]]] = []
    delivered = []
    recipe = None
    contents: dict[tuple[int, int], Mapping] = {tuple(o["position"]): o for o in state["objects"]}
    # 1. tiles whose content changed release their items (a chef may take them)
    released: dict[tuple[int, int], list[_Item]] = {}
    for cell in set(world.tiles) | set(contents):
        if _tile_key(contents.get(cell), fixtures.get(cell)) != _world_tile_key(world, cell):
            released[cell] = world.tiles.pop(cell, [])
            world.pots.pop(cell, None)
    # 2. chefs whose held object changed
    dropped: dict[tuple[int, int], list[_Item]] = {}
    for i, player in enumerate(state["players"]):
        kind = _held_kind(player)
        held = world.held[i]
        before = held[-1].category if held else None
        if kind == before:
            continue
        cell = _facing(player)
        fixture = fixtures.get(cell)
        if previous is not None:
            acted.append((i, cell))
        if kind is None:  # put down, into a pot, or delivered
            if fixture == "serving window" and held and held[-1].category == "soup":
                delivered.append((i, cell, tuple(held)))
                recipe = _soup_state(_held_object(previous, i), "")[0] if previous else None
            else:
                dropped[cell] = held
            world.held[i] = []
        elif before == "dish" and kind == "soup":  # plating: the soup leaves the pot into the dish
            soup = [it for it in released.get(cell, []) if it.category == "soup"]
            world.held[i] = [held[0], soup[0] if soup else new("soup")]
        else:  # picked up from a dispenser or a tile (a held item that changed kind otherwise is a new one)
            taken = released.get(cell, [])
            if taken and taken[0].category == (kind if kind != "soup" else "dish") and fixture != "pot":
                world.held[i] = released.pop(cell)
            else:
                world.held[i] = [new("dish"), new("soup")] if kind == "soup" else [new(kind)]
    # 3. tiles with new content take what was dropped on them or released from them
    for cell, item in contents.items():
        if cell in world.tiles:
            continue
        fixture = fixtures.get(cell)
        pool = released.get(cell, []) + dropped.pop(cell, [])
        if item["name"] == "soup" and fixture == "pot":
            ingredient, count, time = _soup_state(item, "")
            phase = _phase(count, time)
            if phase == "ready":
                soups = [it for it in pool if it.category == "soup"]
                world.tiles[cell] = [soups[0] if soups else new("soup")]
            else:
                kept = [it for it in pool if it.category == ingredient][:count]
                world.tiles[cell] = kept + [new(ingredient) for _ in range(count - len(kept))]
            world.pots[cell] = (ingredient, count, phase)
        else:
            wanted = ["dish", "soup"] if item["name"] == "soup" else [item["name"]]
            if [it.category for it in pool] == wanted:
                world.tiles[cell] = pool
            else:
                world.tiles[cell] = [new(c) for c in wanted]
    return acted, delivered, recipe


def _held_object(state: Mapping, i: int) -> Mapping:
    return state["players"][i].get("held_object") or {}


def _tile_key(item: Mapping | None, fixture: str | None):
    if item is None:
        return None
    if item["name"] == "soup" and fixture == "pot":
        ingredient, count, time = _soup_state(item, "")
        return "pot", ingredient, count, _phase(count, time)
    return item["name"]


def _world_tile_key(world: _World, cell):
    items = world.tiles.get(cell)
    if not items:
        return None
    if cell in world.pots:
        return ("pot", *world.pots[cell])
    return items[-1].category  # a plated soup lies as [dish, soup]


# -- keyframes -------------------------------------------------------------------------------------------


def fixture_id(category: str, cell: tuple[int, int]) -> str:
    return f"{category}@{cell[0]},{cell[1]}"


def event_keyframe(event: Event, previous_state: Mapping, fixtures: Mapping,
                   relevant: frozenset[str] | None = None) -> KeyframeDescription:
    """The keyframe description of one event (trial-wide ids; fixtures only where they have an edge).

    ``relevant``: the ids of the items of one dish's history (:func:`dish_history`); items outside it are left
    out, with their edges, and so are the chefs' contacts with fixtures that hold none of them. None: every item.
    """
    held, tiles, pot_phase = event.world
    chefs = ("chef1", "chef2")
    nodes: dict[str, str] = {c: "chef" for c in chefs}
    edges: list[tuple[str, str, str]] = []

    def keep(item: _Item) -> bool:
        return relevant is None or item.id in relevant

    def fixture(cell) -> str:
        node_id = fixture_id(fixtures[cell], cell)
        nodes[node_id] = fixtures[cell]
        return node_id

    players = event.state["players"]
    for i, player in enumerate(players):
        chef = chefs[i]
        moved = list(player["position"]) != list(previous_state["players"][i]["position"])
        edges.append((chef, chef, "walking" if moved else "standing"))
        for item in held[i][:1]:
            if keep(item):
                nodes[item.id] = item.category
                edges.append((chef, item.id, "hold"))
        if len(held[i]) == 2 and keep(held[i][0]) and keep(held[i][1]):
            nodes[held[i][1].id] = held[i][1].category
            edges.append((held[i][1].id, held[i][0].id, "inside"))
        cell = _facing(player)
        other = players[1 - i]
        if tuple(other["position"]) == cell:
            edges.append((chef, chefs[1 - i], "look at"))
        elif cell in fixtures:
            target = fixture(cell)
            edges += [(chef, target, "on the side of"), (chef, target, "look at")]
    (x0, y0), (x1, y1) = players[0]["position"], players[1]["position"]
    if abs(x0 - x1) + abs(y0 - y1) == 1:
        edges.append(("chef1", "chef2", "next to"))
    for i, cell in event.acted:
        if cell in fixtures and (relevant is None or _touches(event, i, cell, relevant)):
            edges.append((chefs[i], fixture(cell), "in contact with"))
    for cell, items in sorted(tiles.items()):
        items = [item for item in items if keep(item)]
        if cell not in fixtures or not items:
            continue
        place = fixture(cell)
        for item in items:
            nodes[item.id] = item.category
        if cell in pot_phase:
            relation = "inside"
            for item in items:
                edges.append((item.id, place, relation))
            if pot_phase[cell] == "cooking":
                edges.append((place, place, "cooking"))
            elif pot_phase[cell] == "ready":
                edges.append((items[0].id, items[0].id, "ready"))
        else:
            edges.append((items[0].id, place, "above"))
            if len(items) == 2:
                edges.append((items[1].id, items[0].id, "inside"))
    for _, cell, items in event.delivered:  # the dish just set on the window, the soup in it
        if not all(keep(item) for item in items):
            continue
        place = fixture(cell)
        dish, soup = items
        nodes[dish.id], nodes[soup.id] = dish.category, soup.category
        edges += [(dish.id, place, "above"), (soup.id, dish.id, "inside")]
    return KeyframeDescription.build(list(nodes.items()), edges)


def _touches(event: Event, chef: int, cell: tuple[int, int], relevant: frozenset[str]) -> bool:
    """Whether the action of ``chef`` on ``cell`` in ``event`` moved one of the ``relevant`` items: the chef holds
    one now, or the tile does, or the chef delivered one there (what the chef put down or took is in one of them)."""
    held, tiles, _ = event.world
    if any(item.id in relevant for item in held[chef]) or any(item.id in relevant for item in tiles.get(cell, ())):
        return True
    return any(i == chef and any(item.id in relevant for item in items) for i, _, items in event.delivered)


def _placement(event: Event, relevant: frozenset[str]) -> tuple:
    """Where each relevant item is in ``event``: held by which chef, on or in which tile (with a pot's phase)."""
    held, tiles, pot_phase = event.world
    where = []
    for i, items in enumerate(held):
        where += [(item.id, "held", i) for item in items if item.id in relevant]
    for cell, items in tiles.items():
        where += [(item.id, cell, pot_phase.get(cell)) for item in items if item.id in relevant]
    for _, cell, items in event.delivered:
        where += [(item.id, "served", cell) for item in items if item.id in relevant]
    return tuple(sorted(where, key=repr))


@dataclass(frozen=True)
class DishHistory:
    """One delivered dish's causal history: the events (indices into the trial's) and the items it is made of."""

    events: tuple[int, ...]  # from the first ingredient into its pot to the delivery, those that move its items
    items: frozenset[str]  # the ingredients, the soup, the dish


def dish_history(events: list[Event], k: int, delivery: tuple) -> DishHistory:
    """The history of the dish delivered in ``events[k]`` (``delivery``: one of its ``delivered`` entries).

    The soup is followed back to the pot it became ready in, and that pot's ingredients in the event before
    (they were inside it while it cooked); the history starts at the first event in which one of them is in
    that pot: the first ingredient going in. A soup that was never seen in a pot (the converter could not follow
    it) starts at the first event that holds the soup or its dish. Its events are the first and every later one,
    up to the delivery, in which one of its items moves (by either chef: the other chef's actions on the same
    pot, dish or soup are part of it).
    """
    _, _, (dish, soup) = delivery
    items = {dish.id, soup.id}
    ready_at, pot = None, None
    for j in range(k + 1):
        _, tiles, pot_phase = events[j].world
        cell = next((c for c in pot_phase if any(it.id == soup.id for it in tiles.get(c, ()))), None)
        if cell is not None:
            ready_at, pot = j, cell
            break
    start = None
    if ready_at is not None and ready_at > 0:
        ingredients = {it.id for it in events[ready_at - 1].world[1].get(pot, ()) if it.category in INGREDIENTS}
        items |= ingredients
        for j in range(ready_at):
            if any(it.id in ingredients for it in events[j].world[1].get(pot, ())):
                start = j
                break
    relevant = frozenset(items)
    if start is None:
        start = next(j for j in range(k + 1) if _placement(events[j], relevant))
    chosen, previous = [], None
    for j in range(start, k + 1):
        placement = _placement(events[j], relevant)
        if j == start or placement != previous:
            chosen.append(j)
        previous = placement
    return DishHistory(tuple(chosen), relevant)


def trial_snippets(trial: Trial) -> list[Snippet]:
    """One snippet per delivered dish, its whole causal history (see the module docstring)."""
    fixtures = grid_fixtures(trial.layout)
    events = trial_events(trial)
    snippets = []
    states = trial.states
    for k, event in enumerate(events):
        for delivery in event.delivered:
            history = dish_history(events, k, delivery)
            recipe = _soup_state(_held_object(states[event.step - 1], delivery[0]), "")[0]
            frames = drop_repeats(event_keyframe(events[j], states[events[j].step - 1], fixtures, history.items)
                                  for j in history.events)
            snippets.append(Snippet(f"cook {recipe} soup", VENUE, _with_fixtures(frames), source=SOURCE))
    return snippets


def _with_fixtures(frames: list[KeyframeDescription]) -> tuple[KeyframeDescription, ...]:
    """Every fixture of the snippet in each of its keyframes; ids renumbered in order of appearance."""
    order: dict[str, str] = {}  # trial-wide id -> snippet id, in order of first appearance
    fixtures: dict[str, str] = {}
    per_category: dict[str, int] = {}
    for frame in frames:
        for node in frame.nodes:
            if node.id in order:
                continue
            if node.category == "chef":
                order[node.id] = node.id
            else:
                per_category[node.category] = per_category.get(node.category, 0) + 1
                order[node.id] = f"{node.category.replace(' ', '_')}{per_category[node.category]}"
            if "@" in node.id:
                fixtures[node.id] = node.category
    rank = {node_id: k for k, node_id in enumerate(order)}
    out = []
    for frame in frames:
        present = {n.id: n.category for n in frame.nodes}
        present.update(fixtures)
        ids = sorted(present, key=lambda i: (present[i] != "chef", "@" not in i, rank[i]))
        nodes = tuple(Node(order[i], present[i]) for i in ids)
        edges = tuple(Edge(order[e.source], order[e.target], e.categories) for e in frame.edges)
        out.append(KeyframeDescription(nodes, edges))
    return tuple(out)


# -- the dataset -----------------------------------------------------------------------------------------


def convert(directory: str | Path | None = None, seed: int = 0, limit: int | None = None) -> list[Sequence]:
    """Every snippet of both pickles as dataset sequences; ``limit`` converts the first few trials of each."""
    sequences = []
    for name, path in trial_files(directory).items():
        table = load_trials_table(path)
        trials = trials_of(table, Path(path).stem, str(path), limit)
        if name == "test":
            splits = {trial.key: "test" for trial in trials}
        else:
            splits = split_exactly([t.key for t in trials], (1 - VALIDATION_SHARE, VALIDATION_SHARE, 0.0), seed)
        for trial in trials:
            for n, snippet in enumerate(trial_snippets(trial), start=1):
                sequences.append(Sequence(f"{trial.key}/dish{n:02d}", splits[trial.key], snippet))
    return sequences
