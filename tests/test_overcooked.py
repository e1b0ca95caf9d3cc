"""Overcooked human play -> activity snippets: a hand-made game, the real package trials, bad pickles."""

import ast
import json
import os
import pickle
import re
import sys

import pytest

from app.cli import main
from constraints.compiler import compile_constraints
from dsl.spec import load_spec
from generator.data import overcooked
from generator.data.overcooked import Trial, parse_state, trial_events, trial_snippets
from generator.dataset import read_dataset
from generator.errors import MissingPackageError, SourceError
from generator.transitions import apply, decision_sequence

pandas = pytest.importorskip("pandas")

KITCHEN = load_spec("specs/kitchen.yaml")

# (x, y) is layout[y][x]: pot (1, 0), serving window (3, 0), onion dispenser (0, 1), dish dispenser (4, 1)
LAYOUT = ("XPXSX",
          "O   D",
          "XXXXX")
LEFT, RIGHT, UP, DOWN = (-1, 0), (1, 0), (0, -1), (0, 1)


def player(position, orientation, held=None):
    out = {"position": list(position), "orientation": list(orientation)}
    if held is not None:
        out["held_object"] = {**held, "position": list(position)}
    return out


def onion():
    return {"name": "onion"}


def soup(count, time):
    return {"name": "soup", "state": ["onion", count, time]}


def pot(count, time):
    return {"name": "soup", "position": [1, 0], "state": ["onion", count, time]}


def hand_made_game() -> list[dict]:
    """Chef 1 fills the pot (one onion via a counter), chef 2 plates and delivers the soup."""
    idle2 = player((3, 1), DOWN)
    steps = [
        ([player((1, 1), LEFT), idle2], []),                               # 0 start
        ([player((1, 1), LEFT, onion()), idle2], []),                      # 1 takes an onion
        ([player((1, 1), UP, onion()), idle2], []),                        # 2 turns to the pot: no event
        ([player((1, 1), UP), idle2], [pot(1, 0)]),                        # 3 onion into the pot
        ([player((1, 1), LEFT, onion()), idle2], [pot(1, 0)]),             # 4 second onion
        ([player((1, 1), DOWN), idle2], [pot(1, 0), {"name": "onion", "position": [1, 2]}]),  # 5 on a counter
        ([player((1, 1), DOWN, onion()), idle2], [pot(1, 0)]),             # 6 takes it back
        ([player((1, 1), UP), idle2], [pot(2, 0)]),                        # 7 into the pot
        ([player((1, 1), LEFT, onion()), idle2], [pot(2, 0)]),             # 8 third onion
        ([player((1, 1), UP), idle2], [pot(3, 1)]),                        # 9 into the pot: cooking
        ([player((1, 1), UP), idle2], [pot(3, 7)]),                        # 10 the timer only: no event
        ([player((1, 1), UP), idle2], [pot(3, 20)]),                       # 11 ready
        ([player((1, 1), UP), player((3, 1), RIGHT, {"name": "dish"})], [pot(3, 21)]),   # 12 chef 2: a dish
        ([player((2, 1), DOWN), player((1, 1), UP, {"name": "dish"})], [pot(3, 22)]),    # 13 they swap places
        ([player((2, 1), DOWN), player((1, 1), UP, soup(3, 23))], []),                   # 14 plates the soup
        ([player((1, 1), DOWN), player((3, 1), UP, soup(3, 23))], []),                   # 15 walks to the window
        ([player((1, 1), DOWN), player((3, 1), UP)], []),                                # 16 delivers
        ([player((1, 1), LEFT), player((3, 1), UP)], []),                                # 17 after the dish: unused
        ([player((1, 1), LEFT, onion()), player((3, 1), UP)], []),                       # 18 unused
    ]
    return [{"players": players, "objects": {f"{o['position'][0]},{o['position'][1]}": o for o in objects},
             "order_list": ["onion"], "pot_explosion": False} for players, objects in steps]


def as_trial(game, key="hand/made/worker1") -> Trial:
    return Trial(key, "made", LAYOUT, tuple(parse_state(state, f"step {k}") for k, state in enumerate(game)))


def hand_made_trial() -> Trial:
    return as_trial(hand_made_game())


def has(frame, source, category, target=None):
    return frame.has(source, source if target is None else target, category)


# -- events on a hand-made game ----------------------------------------------------------------------------


def test_events_are_the_interactions_only():
    events = trial_events(hand_made_trial())
    assert [e.step for e in events] == [1, 3, 4, 5, 6, 7, 8, 9, 11, 12, 14, 16, 18]
    assert [len(e.delivered) for e in events].count(1) == 1 and events[11].delivered


def test_hand_made_game_gives_the_expected_edges():
    (snippet,) = trial_snippets(hand_made_trial())  # the events after the delivery end no dish
    assert snippet.label == "cook onion soup" and snippet.venue == "kitchen" and snippet.source == "overcooked-human"
    frames = snippet.keyframes
    # the dish's history starts with its first onion going into the pot (taking it from the dispenser is before)
    assert len(frames) == 11
    first_in, second, on_counter, taken_back, second_in, third, cooking, ready, dish, plated, served = frames
    # fixtures that take part are in every keyframe; items only while they exist
    # counter1 is (3, 2) that chef 2 faces, counter2 (1, 2) below chef 1, counter3 (2, 2)
    fixtures = {"onion_dispenser1", "counter1", "pot1", "counter2", "dish_dispenser1", "counter3", "serving_window1"}
    for frame in frames:
        assert {n.id for n in frame.nodes if "_" in n.id or n.category in ("pot", "counter")} == fixtures
    assert [n.id for n in first_in.nodes] == ["chef1", "chef2", "pot1", "counter1", "onion_dispenser1", "counter2",
                                              "dish_dispenser1", "counter3", "serving_window1", "onion1"]
    # picking up at the dispenser
    assert has(second, "chef1", "hold", "onion2") and has(second, "chef1", "in contact with", "onion_dispenser1")
    assert has(second, "chef1", "on the side of", "onion_dispenser1") and has(second, "chef1", "look at",
                                                                               "onion_dispenser1")
    assert has(second, "chef2", "on the side of", "counter1") and not has(second, "chef2", "in contact with",
                                                                           "counter1")
    assert has(second, "chef1", "standing") and has(second, "chef2", "standing")
    # into the pot
    assert has(first_in, "onion1", "inside", "pot1") and has(first_in, "chef1", "in contact with", "pot1")
    assert first_in.edge("chef1", "onion1") is None and not has(first_in, "pot1", "cooking")
    # an item keeps its identity through a counter
    assert has(on_counter, "onion2", "above", "counter2") and on_counter.edge("chef1", "onion2") is None
    assert has(taken_back, "chef1", "hold", "onion2") and "onion3" not in taken_back
    assert has(second_in, "onion2", "inside", "pot1")
    # the third onion starts the cooking
    assert has(third, "chef1", "hold", "onion3")
    assert has(cooking, "pot1", "cooking") and all(has(cooking, o, "inside", "pot1")
                                                     for o in ("onion1", "onion2", "onion3"))
    # ready: the soup replaces the onions; nobody acted
    assert has(ready, "soup1", "inside", "pot1") and has(ready, "soup1", "ready") and "onion1" not in ready
    assert not has(ready, "pot1", "cooking") and not any("in contact with" in e.categories for e in ready.edges)
    assert has(dish, "chef2", "hold", "dish1") and has(dish, "chef2", "in contact with", "dish_dispenser1")
    # plating: the soup in the held dish; the chefs had swapped places before, without an event
    assert has(plated, "chef2", "hold", "dish1") and has(plated, "soup1", "inside", "dish1")
    assert has(plated, "chef2", "in contact with", "pot1") and has(plated, "chef1", "on the side of", "counter3")
    assert has(plated, "chef1", "next to", "chef2") and "pot1" not in {e.source for e in plated.edges}
    # delivery: the dish set on the window, the chef that served it there; it walked there
    assert has(served, "dish1", "above", "serving_window1") and has(served, "soup1", "inside", "dish1")
    assert has(served, "chef2", "in contact with", "serving_window1") and served.edge("chef2", "dish1") is None
    assert has(served, "chef1", "standing") and has(served, "chef2", "standing")
    assert has(dish, "chef2", "standing")


def test_hand_made_game_compiles_against_the_kitchen_spec():
    (snippet,) = trial_snippets(hand_made_trial())
    compiled = compile_constraints(KITCHEN, snippet.keyframes)
    assert compiled.n_frames == len(snippet.keyframes)
    # the hold and inside edges become attachments (the held onion follows the hand)
    assert any(a.edge == "hold" and a.child == "onion2" for a in compiled.attachments)


def test_walking_is_a_move_in_the_step_before():
    game = hand_made_game()
    game[13]["players"][1]["position"] = [1, 1]
    game[14]["players"][1]["position"] = [1, 1]
    game[13]["players"][0]["position"] = [2, 1]
    game[14]["players"][0]["position"] = [3, 1]  # chef 1 moves while chef 2 plates
    (snippet,) = trial_snippets(as_trial(game))
    plated = snippet.keyframes[9]
    assert has(plated, "chef1", "walking") and has(plated, "chef2", "standing")


def overlapping_dishes_game() -> list[dict]:
    """Two dishes from one pot: the second one's first onion goes in while the first dish is still being served."""
    game = hand_made_game()[:15]  # up to chef 2 plating the first soup
    states = [
        ([player((1, 1), LEFT), player((3, 1), UP, soup(3, 23))], []),                  # 15 chef 2 to the window
        ([player((1, 1), LEFT, onion()), player((3, 1), UP, soup(3, 23))], []),         # 16 chef 1: an onion
        ([player((1, 1), UP), player((3, 1), UP, soup(3, 23))], [pot(1, 0)]),           # 17 into the pot: dish 2
        ([player((1, 1), UP), player((3, 1), UP)], [pot(1, 0)]),                        # 18 dish 1 delivered
        ([player((1, 1), LEFT, onion()), player((3, 1), UP)], [pot(1, 0)]),             # 19
        ([player((1, 1), UP), player((3, 1), UP)], [pot(2, 0)]),                        # 20
        ([player((1, 1), LEFT, onion()), player((3, 1), UP)], [pot(2, 0)]),             # 21
        ([player((1, 1), UP), player((3, 1), UP)], [pot(3, 1)]),                        # 22 cooking
        ([player((1, 1), UP), player((3, 1), UP)], [pot(3, 20)]),                       # 23 ready
        ([player((1, 1), UP), player((3, 1), RIGHT, {"name": "dish"})], [pot(3, 21)]),  # 24 a dish
        ([player((2, 1), DOWN), player((1, 1), UP, {"name": "dish"})], [pot(3, 22)]),   # 25 swap places
        ([player((2, 1), DOWN), player((1, 1), UP, soup(3, 23))], []),                  # 26 plated
        ([player((1, 1), DOWN), player((3, 1), UP, soup(3, 23))], []),                  # 27
        ([player((1, 1), DOWN), player((3, 1), UP)], []),                               # 28 dish 2 delivered
    ]
    game += [{"players": players, "objects": {f"{o['position'][0]},{o['position'][1]}": o for o in objects},
              "order_list": ["onion"], "pot_explosion": False} for players, objects in states]
    return game


def test_a_dish_started_before_the_previous_delivery_keeps_its_start():
    first, second = trial_snippets(as_trial(overlapping_dishes_game()))
    onions = [{n.id for n in frame.nodes if n.category == "onion"} for frame in second.keyframes]
    start = second.keyframes[0]
    # it starts with its first onion going into the pot (step 17), before the first dish is served (step 18)
    assert onions[0] == {"onion1"} and has(start, "onion1", "inside", "pot1")
    assert has(start, "chef1", "in contact with", "pot1") and start.edge("chef1", "onion1") is None
    assert set().union(*onions) == {"onion1", "onion2", "onion3"}
    assert has(second.keyframes[-1], "dish1", "above", "serving_window1")
    # each history holds its own items only: the first dish's last keyframe has no onion of the second
    assert not any(n.category == "onion" for n in first.keyframes[-1].nodes)
    assert has(first.keyframes[-1], "dish1", "above", "serving_window1")
    # and the chef's touch of the pot for the second dish is not part of the first dish
    assert all(not has(frame, "chef1", "in contact with", "pot1") or any(n.category == "onion" for n in frame.nodes)
               for frame in first.keyframes[:7])


# -- through the pickles: a tiny trials table written here ---------------------------------------------------


def write_tables(folder, train_games, test_games, **extra):
    folder.mkdir(parents=True, exist_ok=True)
    for name, games in (("train", train_games), ("test", test_games)):
        rows = []
        for worker, game in enumerate(games, start=1):
            for step, state in enumerate(game):
                rows.append({"state": state if isinstance(state, str) else repr(state), "layout": repr(list(LAYOUT)),
                             "layout_name": "made", "workerid_num": worker, "cur_gameloop": float(step), **extra})
        table = pandas.DataFrame(rows).astype(object).astype({"workerid_num": "int64", "cur_gameloop": "float64"})
        table = table.sample(frac=1.0, random_state=0)  # row order must not matter
        table.to_pickle(folder / f"clean_{name}_trials.pickle")
    return folder


def test_cli_converts_a_trials_folder(tmp_path, capsys):
    folder = write_tables(tmp_path / "trials", [hand_made_game()] * 3, [hand_made_game()])
    out = tmp_path / "out" / "overcooked.jsonl"
    assert main(["data", "overcooked", "--trials", str(folder), "-o", str(out)]) == 0
    assert "4 sequences, 44 keyframes" in capsys.readouterr().out
    sequences = read_dataset(out)
    assert [s.id for s in sequences] == [f"clean_{name}_trials/made/worker{w}/dish01"
                                         for name, w in (("train", 1), ("train", 2), ("train", 3), ("test", 1))]
    assert [s.split for s in sequences][-1] == "test" and {s.split for s in sequences[:3]} <= {"train", "validation"}
    assert sequences[0].snippet == trial_snippets(hand_made_trial())[0]
    again = tmp_path / "again.jsonl"
    assert main(["data", "overcooked", "--trials", str(folder), "-o", str(again)]) == 0
    assert again.read_bytes() == out.read_bytes()


# -- bad input: one message, exit code 2, no output file -------------------------------------------------------


class _Foreign:
    def __reduce__(self):
        return (os.system, ("echo never",))


def bad_input_cases(tmp_path):
    good = write_tables(tmp_path / "good", [hand_made_game()], [hand_made_game()])
    cases = {}

    def folder_with(name, writer):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "clean_test_trials.pickle").write_bytes((good / "clean_test_trials.pickle").read_bytes())
        writer(folder / "clean_train_trials.pickle")
        return folder

    cases["corrupt"] = (folder_with("corrupt", lambda p: p.write_bytes(
        (good / "clean_train_trials.pickle").read_bytes()[:500])), "not a readable pickle")
    cases["foreign"] = (folder_with("foreign", lambda p: p.write_bytes(pickle.dumps(_Foreign()))),
                        r"not an overcooked-ai trials pickle: it refers to (posix|nt)\.system")
    cases["dict"] = (folder_with("dict", lambda p: p.write_bytes(pickle.dumps({"state": []}))), "holds a dict")
    cases["columns"] = (folder_with("columns", lambda p: pandas.DataFrame({"x": [1]}).to_pickle(p)),
                        "no column 'state', 'layout'")
    game = hand_made_game()
    game[3] = "{'players': [1, 2"
    cases["state"] = (write_tables(tmp_path / "state", [game], [hand_made_game()]),
                      "trial clean_train_trials/made/worker1, step 3: not a JSON or Python literal")
    cases["missing"] = (tmp_path / "empty", "empty: no clean_train_trials.pickle and no clean_test_trials.pickle")
    (tmp_path / "empty").mkdir()
    return cases


@pytest.mark.parametrize("case", ["corrupt", "foreign", "dict", "columns", "state", "missing"])
def test_bad_trials_exit_2_without_output(tmp_path, capsys, case):
    folder, message = bad_input_cases(tmp_path)[case]
    out = tmp_path / "out.jsonl"
    assert main(["data", "overcooked", "--trials", str(folder), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err
    assert re.search(message, err), err
    assert not out.exists() and list(tmp_path.glob(".out.jsonl*")) == []


def test_missing_package_is_one_message(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(overcooked.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(MissingPackageError, match="overcooked-ai==1.1.0 package is not installed"):
        overcooked.package_trials_dir()
    out = tmp_path / "o.jsonl"
    assert main(["data", "overcooked", "-o", str(out)]) == 2
    assert "make install" in capsys.readouterr().err and not out.exists()


def test_a_foreign_pickle_runs_no_code(tmp_path, monkeypatch):
    path = tmp_path / "p.pickle"
    path.write_bytes(pickle.dumps(_Foreign()))
    calls = []
    monkeypatch.setattr(os, "system", lambda command: calls.append(command))
    with pytest.raises(SourceError):
        overcooked.load_trials_table(path)
    assert calls == []


# -- the real trials shipped in overcooked-ai 1.1.0 -----------------------------------------------------------


@pytest.fixture(scope="module")
def package_files():
    try:
        return overcooked.trial_files()
    except MissingPackageError:
        pytest.skip("overcooked-ai is not installed (make install installs it)")


def test_real_tables_hold_the_published_trials(package_files):
    train = overcooked.load_trials_table(package_files["train"])
    test = overcooked.load_trials_table(package_files["test"])
    assert len(train) == 46729 and len(test) == 44373
    assert train.groupby(["layout_name", "workerid_num"]).ngroups == 39
    assert test.groupby(["layout_name", "workerid_num"]).ngroups == 37
    assert set(train["layout_name"]) == {"asymmetric_advantages", "coordination_ring", "cramped_room", "random0",
                                         "random3"}


def test_real_trials_convert_and_compile(package_files):
    train = overcooked.load_trials_table(package_files["train"])
    trials = overcooked.trials_of(train, "clean_train_trials", "train", limit=2)
    assert [t.key for t in trials] == ["clean_train_trials/asymmetric_advantages/worker2",
                                       "clean_train_trials/asymmetric_advantages/worker3"]
    for trial in trials:
        worker = int(trial.key.rsplit("worker", 1)[1])
        rows = train[(train.layout_name == trial.layout_name) & (train.workerid_num == worker)]
        events = trial_events(trial)
        # every reward of the game is one delivery found in the states
        assert sum(len(e.delivered) for e in events) == int((rows.reward > 0).sum()) > 10
        snippets = trial_snippets(trial)
        assert len(snippets) == int((rows.reward > 0).sum())
        for snippet in snippets[:: max(1, len(snippets) // 6)]:
            assert snippet.label == "cook onion soup" and len(snippet.keyframes) >= 2
            compile_constraints(KITCHEN, snippet.keyframes)
            structures = [f.structure() for f in snippet.keyframes]
            assert all(a != b for a, b in zip(structures, structures[1:], strict=False))
            for k, (g_k, g_next) in enumerate(zip(snippet.keyframes, snippet.keyframes[1:], strict=False)):
                assert apply(g_k, decision_sequence(g_k, g_next, rng=k)).structure() == g_next.structure()
            # it ends with the dish set on a serving window
            assert any("above" in e.categories and e.target.startswith("serving_window")
                       for e in snippet.keyframes[-1].edges)


def test_real_conversion_keeps_the_package_split(package_files):
    sequences = overcooked.convert(limit=1)
    ids = [s.id for s in sequences]
    assert len(ids) == len(set(ids)) > 20
    train = [s for s in sequences if s.id.startswith("clean_train_trials/")]
    test = [s for s in sequences if s.id.startswith("clean_test_trials/")]
    assert train and test and len(train) + len(test) == len(sequences)
    assert {s.split for s in test} == {"test"} and {s.split for s in train} == {"train"}


def _literal(text):
    try:
        return json.loads(text)
    except ValueError:
        return ast.literal_eval(text)


def deliveries_in_the_table(table) -> dict[tuple[str, int], int]:
    """Per trial (layout, worker), the dishes delivered, counted from the table alone with pandas: the game scores
    5 for each soup served in the step from a row's state to its next state; in each scoring row, that many chefs
    hold a soup in the state, face a serving window (``S``) and hold nothing in the next state."""
    scored = table[table["reward"] > 0]
    for row in scored.itertuples():
        grid = _literal(row.layout)
        state, after = _literal(row.state), _literal(row.next_state)
        served = 0
        for before, now in zip(state["players"], after["players"], strict=True):
            held, kept = before.get("held_object"), now.get("held_object")
            (x, y), (dx, dy) = before["position"], before["orientation"]
            served += bool(held and held["name"] == "soup" and not kept and grid[y + dy][x + dx] == "S")
        assert served * 5 == row.reward, (row.layout_name, row.workerid_num, row.cur_gameloop)
    counts = (table.groupby(["layout_name", "workerid_num"])["reward"].sum() / 5).astype(int)
    return {(layout, int(worker)): int(n) for (layout, worker), n in counts.items()}


def test_every_delivered_dish_of_every_trial_is_one_snippet(package_files):
    """The issue's count: the deliveries of each trial, from the trial data itself, against the dataset's snippets."""
    sequences = overcooked.convert()
    snippets: dict[tuple[str, str, int], int] = {}
    for s in sequences:
        pickle_name, layout, worker, _ = s.id.split("/")
        key = (pickle_name, layout, int(worker.removeprefix("worker")))
        snippets[key] = snippets.get(key, 0) + 1
    total = 0
    for path in package_files.values():
        delivered = deliveries_in_the_table(overcooked.load_trials_table(path))
        assert len(delivered) in (37, 39)
        for (layout, worker), n in delivered.items():
            assert snippets.get((path.stem, layout, worker), 0) == n, (path.stem, layout, worker)
        total += sum(delivered.values())
    assert len(sequences) == total == 1363
    by_split = {split: sum(s.split == split for s in sequences) for split in ("train", "validation", "test")}
    assert by_split == {"train": 593, "validation": 100, "test": 670}  # the README's counts
    for s in sequences[::97]:  # each ends with its dish served
        assert any("above" in e.categories and e.target.startswith("serving_window")
                   for e in s.snippet.keyframes[-1].edges)


def test_missing_pandas_is_one_message(tmp_path, capsys, monkeypatch):
    folder = write_tables(tmp_path / "trials", [hand_made_game()], [hand_made_game()])
    monkeypatch.setitem(sys.modules, "pandas", None)  # `import pandas` now fails as if it were not installed
    out = tmp_path / "o.jsonl"
    assert main(["data", "overcooked", "--trials", str(folder), "-o", str(out)]) == 2
    assert "pandas is not installed: run `make install`" in capsys.readouterr().err and not out.exists()
