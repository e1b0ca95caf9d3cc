"""Interactive sessions (section 7.3) over scripted action lists, with the shipped kitchen generator."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from app.interactive.scripted import ScriptedPlayer, score
from app.interactive.session import HANDS, Action, IllegalAction, Session, session_state
from app.scene import scene_from_dict
from dsl.spec import load_spec
from generator.checkpoint import load_model
from snippet.errors import UserError

ROOT = Path(__file__).resolve().parent.parent
KITCHEN = load_spec(ROOT / "specs" / "kitchen.yaml")
LABEL = "cook onion soup"


@pytest.fixture(scope="module")
def kitchen_model():
    return load_model(ROOT / "generator" / "models" / "kitchen.pt")


def new_session(model, seed: int = 0, **options) -> Session:
    return Session(model, KITCHEN, LABEL, seed=seed, **options)


def walk_to(session: Session, node_id: str) -> None:
    """Move the player in front of a side of furniture ``node_id`` (the scripted player's spots)."""
    player = ScriptedPlayer(session)
    x, y, _ = session.view_poses()[node_id].position
    for spot in sorted(player.spots(), key=lambda s: math.hypot(s[0] - x, s[1] - y)):
        try:
            session.move(*spot)
        except IllegalAction:
            continue
        if session.distance(node_id) <= 0.6:
            return
    pytest.fail(f"no free spot in front of {node_id} in this generated kitchen")


def first_of(session: Session, category: str) -> str:
    return next(n.id for n in session.keyframe.nodes if n.category == category)


def find(session: Session, verb: str, **fields) -> Action:
    for action in session.actions():
        if action.verb == verb and all(getattr(action, k) == v for k, v in fields.items()):
            return action
    raise AssertionError(f"no {verb} {fields} among {[a.text for a in session.actions()]}")


def test_a_session_starts_with_a_posed_keyframe_and_a_player(kitchen_model):
    session = new_session(kitchen_model)
    assert len(session.keyframes) == len(session.poses) == 1
    frame = session.keyframe
    assert KITCHEN.categories[frame.node(session.player).category].is_character
    assert set(session.poses[0]) == {n.id for n in frame.nodes}
    assert any(a.verb == "wait" for a in session.actions())


def test_a_scripted_cooking_run(kitchen_model):
    """Get onions at a dispenser, a refused third, one into a pot; after each step the player's character is
    exactly where the player put it, its edges are the player's, and furniture has not moved."""
    session = new_session(kitchen_model)
    dispenser = first_of(session, "onion dispenser")
    walk_to(session, dispenser)
    where = session.player_pose.position
    furniture = {n.id: session.poses[-1][n.id] for n in session.keyframe.nodes
                 if KITCHEN.categories[n.category].kind == "furniture"}

    while len(session.held()) >= HANDS:  # start with a free hand
        session.step(find(session, "put", item=session.held()[0]))
    held_before = set(session.held())
    step = session.step(find(session, "get", target=dispenser, category="onion"))
    new = set(session.held()) - held_before
    assert len(new) == 1 and session.keyframe.node(new.pop()).category == "onion"
    assert held_before <= set(session.held())
    assert step.poses[session.player].position == where  # the player's character stays where it was put
    mine = {(e.target, c) for e in step.keyframe.edges if e.source == session.player for c in e.categories}
    assert mine == {(item, "hold") for item in session.held()} | {
        (dispenser, "in contact with"), (dispenser, "look at"), (dispenser, "on the side of"),
        (session.player, "standing")}
    for node_id, pose in furniture.items():
        if node_id in step.poses:
            assert step.poses[node_id] == pose

    while len(session.held()) < HANDS:
        session.step(find(session, "get", target=dispenser, category="onion"))
    assert len(session.held()) == HANDS
    before = (list(session.keyframes), session.held())
    with pytest.raises(IllegalAction, match="hands are full"):
        session.step(Action("get", target=dispenser, category="onion"))
    assert (list(session.keyframes), session.held()) == before  # refused: nothing changed

    pot = first_of(session, "pot")
    walk_to(session, pot)
    onion = next(i for i in session.held() if session.keyframe.node(i).category == "onion")
    step = session.step(find(session, "put", item=onion, target=pot, edge="inside"))
    assert onion not in session.held()
    assert any(e.source == onion and e.target == pot and "inside" in e.categories for e in step.keyframe.edges)
    assert step.satisfied <= step.total and step.seconds["total"] > 0


def test_illegal_actions_are_refused_with_a_message_and_change_nothing(kitchen_model):
    session = new_session(kitchen_model)
    count = len(session.keyframes)
    with pytest.raises(IllegalAction, match="there is no 'onion-999'"):
        session.step({"verb": "pick up", "item": "onion-999"})
    far = max((n.id for n in session.keyframe.nodes if KITCHEN.categories[n.category].kind == "furniture"),
              key=session.distance)
    with pytest.raises(IllegalAction, match="walk to it first"):
        session.step(Action("cook", target=far, edge="cooking"))
    with pytest.raises(IllegalAction, match="does not hold"):
        session.step(Action("put", item=far, target=far, edge="above"))
    with pytest.raises(IllegalAction, match="verb"):
        session.step({"target": far})
    with pytest.raises(IllegalAction, match="unknown action field"):
        session.step({"verb": "wait", "how": "slowly"})
    assert len(session.keyframes) == count
    assert isinstance(IllegalAction("x"), UserError)


def test_moves_are_refused_outside_the_room_and_into_furniture(kitchen_model):
    session = new_session(kitchen_model)
    start = session.player_pose
    with pytest.raises(IllegalAction, match="outside"):
        session.move(10.0, 0.0)
    counter = session.view_poses()[first_of(session, "counter")]
    with pytest.raises(IllegalAction, match="bump into"):
        session.move(counter.position[0], counter.position[1])
    with pytest.raises(IllegalAction, match="finite"):
        session.move(float("nan"), 0.0)
    with pytest.raises(IllegalAction, match="finite numbers"):
        session.move("a", 0.0)
    assert session.player_pose == start


def test_the_same_seed_and_actions_give_the_same_session(kitchen_model):
    def play(seed):
        session = new_session(kitchen_model, seed)
        ScriptedPlayer(session, seed).play(4)
        return session.keyframes, session.poses, [s.action for s in session.steps]

    assert play(3) == play(3)
    assert play(3)[0] != play(4)[0]


def test_the_model_never_acts_for_the_player(kitchen_model):
    """Over scripted sessions: the player's outgoing edges in every new keyframe are exactly those its action
    made (:meth:`Session.partial`), never the model's."""
    for seed in range(3):
        session = new_session(kitchen_model, seed)
        player = ScriptedPlayer(session, seed)
        for _ in range(6):
            choice = player.choose()
            if choice.spot is not None:
                session.move(*choice.spot)
            partial, _, _ = session.partial(choice.action)
            step = session.step(choice.action)
            wanted = {(e.target, c) for e in partial.edges if e.source == session.player for c in e.categories}
            got = {(e.target, c) for e in step.keyframe.edges if e.source == session.player for c in e.categories}
            assert got == wanted, choice.action.text


def test_a_real_item_cannot_be_moved_by_the_player(kitchen_model):
    scene = scene_from_dict({
        "venue": "kitchen",
        "instances": [
            {"id": "real-counter", "category": "counter", "position": [0.0, 0.0, 0.0], "orientation": 0.0},
            {"id": "real-onion", "category": "onion", "position": [0.0, 0.0, 0.9], "orientation": 0.0},
        ],
        "relations": [{"source": "real-onion", "target": "real-counter", "categories": ["above"]}],
    }, KITCHEN, "room.json")
    session = new_session(kitchen_model, scene=scene)
    assert session.poses[0]["real-onion"].position == (0.0, 0.0, 0.9)
    walk_to(session, "real-counter")
    assert not any(a.item == "real-onion" for a in session.actions())
    with pytest.raises(IllegalAction, match="real onion: the player cannot move it"):
        session.step(Action("pick up", item="real-onion"))
    step = session.step(Action("wait"))
    assert step.poses["real-onion"].position == (0.0, 0.0, 0.9)
    assert step.poses["real-counter"].position == (0.0, 0.0, 0.0)


def test_the_state_for_the_page_is_json_and_lists_the_actions(kitchen_model):
    session = new_session(kitchen_model)
    state = json.loads(json.dumps(session_state(session, "hello")))
    assert state["player"] == session.player and state["keyframe"] == 1 and state["message"] == "hello"
    assert [a["text"] for a in state["actions"]] == [a.text for a in session.actions()]
    assert set(state["poses"]) == {n["id"] for n in state["nodes"]}
    assert state["last"] is None
    session.step(Action("wait"))
    state = session_state(session)
    assert state["keyframe"] == 2 and state["last"]["action"] == "wait" and len(state["history"]) == 2


def test_the_page_draws_characters_as_the_checks_bands(kitchen_model):
    # the play page's top-down view draws a character as the bands app/check.py measures (the torso solid, the
    # rest beneath), not its bounding footprint: the state carries them, in the character's frame, torso marked
    session = new_session(kitchen_model)
    state = json.loads(json.dumps(session_state(session)))
    characters = {n["category"] for n in state["nodes"] if session.spec.categories[n["category"]].is_character}
    assert characters
    for name, category in state["categories"].items():
        spec = session.spec.categories[name]
        if not spec.is_character:
            assert "bands" not in category
            continue
        bands = category["bands"]
        assert [b["name"] for b in bands] == [b.name for b in sorted(spec.bands, key=lambda b: (b.low, b.high))]
        assert [b["name"] for b in bands if b["torso"]] == [spec.torso.name]
        torso = next(b for b in bands if b["torso"])
        assert torso["circle"] == pytest.approx(spec.torso.footprint.radius, abs=1e-4)
        assert torso["circle"] < category["footprint"]["circle"]  # smaller than the disc it used to draw


def test_the_scripted_player_prefers_progress(kitchen_model):
    assert score(Action("serve", target="w", item="x", edge="above")) > score(Action("get", target="d",
                                                                                       category="onion"))
    assert score(Action("put", target="p", item="o", edge="inside")) > score(Action("put", target="c", item="o",
                                                                                     edge="above"))
    assert score(Action("wait")) < score(Action("look at", target="chef-1"))
    session = new_session(kitchen_model, 1)
    steps = ScriptedPlayer(session, 1).play(10)
    verbs = [s.action.verb for s in steps]
    assert verbs.count("wait") <= 2 and len(set(verbs)) >= 3
    # it does not undo itself: no action repeated right after itself
    assert all(a.action != b.action for a, b in zip(steps, steps[1:], strict=False))


def test_a_forced_edge_deletion_whose_node_went_first_is_no_error(kitchen_model):
    """A forced decision may name an edge that an earlier decision of the transition removed with its node."""
    from generator.sampling import Sampler
    from generator.transitions import DeleteEdge, DeleteNode

    session = new_session(kitchen_model)
    frame = session.keyframe
    edge = next(e for e in frame.edges if not e.is_self)
    category = sorted(edge.categories)[0]
    forced = [DeleteNode(edge.target), DeleteEdge(edge.source, edge.target, category)]
    sample = Sampler(kitchen_model.model, LABEL, 0).sample(1, history=[frame], forced=forced, terminate=False)
    assert edge.target not in sample.keyframes[0]


@pytest.fixture(scope="module")
def venues_model():
    return load_model(ROOT / "generator" / "models" / "venues.pt")


def test_a_seated_player_stays_seated_until_they_walk_away(venues_model):
    restaurant = load_spec(ROOT / "specs" / "restaurant.yaml")
    for seed in range(20):
        session = Session(venues_model, restaurant, "serve food", seed=seed)
        if session.seated():
            break
    else:
        pytest.fail("no seed in 0..19 seats the player")
    seat = next(e.target for e in session.keyframe.edges if e.source == session.player and "sit on" in e.categories)
    step = session.step(Action("wait"))
    mine = {(e.target, c) for e in step.keyframe.edges if e.source == session.player for c in e.categories}
    assert (seat, "sit on") in mine and (session.player, "sitting") in mine
    assert step.poses[session.player] == session.poses[-2][session.player]
    x, y, _ = session.player_pose.position
    for angle in range(0, 360, 30):  # get up and step away from the chair
        try:
            session.move(x + 0.7 * math.cos(math.radians(angle)), y + 0.7 * math.sin(math.radians(angle)))
            break
        except IllegalAction:
            continue
    else:
        pytest.fail("the seated player cannot step away in any direction")
    step = session.step(Action("wait"))
    mine = {(e.target, c) for e in step.keyframe.edges if e.source == session.player for c in e.categories}
    assert not any(c in ("sit on", "sitting") for _, c in mine)
    me = session.keyframe.node(session.player).category
    assert ((session.player, "standing") in mine) == ((me, me, "standing") in session.triples)
    assert step.poses[session.player].position == session.player_pose.position


def test_a_real_character_cannot_be_the_player(kitchen_model):
    scene = scene_from_dict({"venue": "kitchen", "instances": [
        {"id": "real-chef", "category": "chef", "position": [1.5, 1.0, 0.0], "body": 0.0}]}, KITCHEN, "room.json")
    with pytest.raises(UserError, match="real instance"):
        new_session(kitchen_model, scene=scene, player="real-chef")
    session = new_session(kitchen_model, scene=scene)
    assert session.player != "real-chef"
