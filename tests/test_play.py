"""``snippet play`` (section 7.3): the play server over HTTP on 127.0.0.1, the command, and the page in headless
Chromium with a real session of the shipped kitchen model."""

from __future__ import annotations

import http.client
import json
import math
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from chromium import headless_chromium

from app.cli import main
from app.interactive.play import HOST, MAX_BODY, MOVE_STEP, PlayServer
from app.interactive.session import IllegalAction, Session
from app.run import keyframe_lines
from dsl.spec import load_spec
from generator.checkpoint import load_model

ROOT = Path(__file__).resolve().parent.parent
LABEL = "cook onion soup"  # the shipped kitchen model's label


@pytest.fixture(scope="module")
def kitchen():
    """The shipped kitchen model and spec, and the first seed whose player starts with one item in hand and a
    dispenser within reach (what the tests of getting and of a third item need; found, not assumed, so that a
    retrained model still has one)."""
    model = load_model(ROOT / "generator" / "models" / "kitchen.pt")
    spec = load_spec(ROOT / "specs" / "kitchen.yaml")
    for seed in range(100):  # the whole-dish kitchen model (issue 16) starts so at seed 48
        session = Session(model, spec, LABEL, seed=seed)
        if len(session.held()) == 1 and any(a.verb == "get" for a in session.actions()):
            return model, spec, seed
    pytest.fail(f"no seed of 0-99 starts {LABEL!r} with one item in hand next to a dispenser")


def _serve(session) -> PlayServer:
    server = PlayServer(session)
    threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True).start()
    return server


def _kitchen_server(kitchen):
    """A session of the kitchen fixture's seed behind a server on a free port, stopped afterwards."""
    model, spec, seed = kitchen
    served = _serve(Session(model, spec, LABEL, seed=seed))
    yield served
    served.shutdown()
    served.server_close()


@pytest.fixture
def server(kitchen):
    """A fresh session behind a server on a free port; its player holds one item, next to a dispenser."""
    yield from _kitchen_server(kitchen)


@pytest.fixture(scope="module")
def unchanged(kitchen):
    """One server for the tests of requests that must change nothing (each asserts that nothing changed)."""
    yield from _kitchen_server(kitchen)


def _call(server, method: str, path: str, body=None, *, raw: bytes | None = None, headers=None):
    """(status, JSON answer) of one request; ``body`` is sent as JSON, ``raw`` as it is."""
    connection = http.client.HTTPConnection(*server.server_address[:2], timeout=30)
    try:
        data = raw if raw is not None else None if body is None else json.dumps(body).encode()
        sent = {"Content-Type": "application/json"} if data is not None else {}
        sent.update(headers or {})
        connection.request(method, path, body=data, headers=sent)
        response = connection.getresponse()
        payload = response.read()
        return response.status, json.loads(payload) if "json" in response.getheader("Content-Type", "") else payload
    finally:
        connection.close()


def _without_message(state: dict) -> dict:
    return {k: v for k, v in state.items() if k != "message"}


# -- the server ------------------------------------------------------------------------------------------------


def _other_address() -> str | None:
    """An address of this machine that is not the loopback one (the one its default route leaves from)."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.connect(("192.0.2.1", 9))  # a UDP connect sends nothing: it only picks the interface
        address = probe.getsockname()[0]
    except OSError:
        return None
    finally:
        probe.close()
    return None if address.startswith("127.") or address == "0.0.0.0" else address


def test_the_server_listens_on_loopback_only(unchanged):
    host, port = unchanged.server_address[:2]
    assert host == HOST == "127.0.0.1" and port > 0
    assert unchanged.url == f"http://127.0.0.1:{port}/"
    other = _other_address()
    if other is not None:  # the same port on the machine's network address: nobody there
        with pytest.raises(OSError):
            socket.create_connection((other, port), timeout=2).close()


def test_the_state_is_the_sessions(unchanged):
    status, state = _call(unchanged, "GET", "/api/state")
    session = unchanged.session
    assert status == 200
    assert state["label"] == LABEL and state["venue"] == "kitchen" and state["keyframe"] == 1
    assert state["player"] == session.player
    assert [n["id"] for n in state["nodes"]] == [n.id for n in session.keyframe.nodes]
    assert set(state["poses"]) == {n.id for n in session.keyframe.nodes}
    assert set(state["categories"]) == {n.category for n in session.keyframe.nodes}
    assert [a["text"] for a in state["actions"]] == [a.text for a in session.actions()]
    assert [a["index"] for a in state["actions"]] == list(range(len(state["actions"])))
    assert state["held"] == session.held() and len(state["history"]) == 1
    assert state["last"] is None and state["message"] == ""
    assert state["move_step"] == MOVE_STEP and state["reach"] > 0
    assert set(state["edge_colours"]) >= {c for e in state["edges"] if e["source"] != e["target"]
                                          for c in e["categories"]}


def test_a_step_by_index_is_the_sessions_step(server, kitchen):
    _, state = _call(server, "GET", "/api/state")
    index, chosen = next((a["index"], a) for a in state["actions"] if a["verb"] == "get")
    status, after = _call(server, "POST", "/api/step", {"index": index})
    assert status == 200, after
    assert after["keyframe"] == 2 and len(after["history"]) == 2 and after["message"] == ""
    assert after["last"]["action"] == chosen["text"]
    assert 0 <= after["last"]["satisfied"] <= after["last"]["total"] and after["last"]["seconds"]["total"] > 0
    new = {n["id"] for n in after["nodes"]} - {n["id"] for n in state["nodes"]}
    assert len(new) == 1 and new <= set(after["held"])  # the onion got from the dispenser is in the hand
    # the same seed and the same action taken directly: the same keyframe and poses
    model, spec, seed = kitchen
    direct = Session(model, spec, LABEL, seed=seed)
    direct.step(direct.actions()[index])
    assert [n.id for n in direct.keyframe.nodes] == [n["id"] for n in after["nodes"]]
    assert sorted((e.source, e.target, sorted(e.categories)) for e in direct.keyframe.edges) == \
        sorted((e["source"], e["target"], e["categories"]) for e in after["edges"])
    px, py, _ = direct.player_pose.position
    assert after["poses"][direct.player]["x"] == pytest.approx(px, abs=1e-4)
    assert after["poses"][direct.player]["y"] == pytest.approx(py, abs=1e-4)


def test_a_step_by_action_takes_the_action_given(server):
    _, state = _call(server, "GET", "/api/state")
    wait = next(a for a in state["actions"] if a["verb"] == "wait")
    status, after = _call(server, "POST", "/api/step", {"action": {"verb": wait["verb"]}})
    assert status == 200 and after["keyframe"] == 2 and after["last"]["action"] == "wait"


@pytest.mark.parametrize("request_body, expected", [
    ({"action": {"verb": "pick up", "item": "ghost-99"}}, "there is no 'ghost-99' in the kitchen now"),
    ({"action": {"verb": "juggle"}}, "'juggle' is not something {player} can do"),
    ({"index": 99}, "there is no action 99 now"),
])
def test_an_illegal_action_is_refused_and_the_session_goes_on(server, request_body, expected):
    _, before = _call(server, "GET", "/api/state")
    expected = expected.format(player=before["player"])
    status, state = _call(server, "POST", "/api/step", request_body)
    assert status == 409
    assert expected in state["message"], state["message"]
    assert _without_message(state) == _without_message(before)  # nothing changed
    assert len(server.session.keyframes) == 1
    status, after = _call(server, "POST", "/api/step", {"action": {"verb": "wait"}})  # and it goes on
    assert status == 200 and after["keyframe"] == 2 and after["message"] == ""


def test_a_third_item_in_hand_is_refused(server):
    _, state = _call(server, "GET", "/api/state")
    assert len(state["held"]) == 1  # the player starts with one item (the fixture's seed)
    get = next(a for a in state["actions"] if a["verb"] == "get")
    action = {k: get[k] for k in ("verb", "target", "category")}
    status, state = _call(server, "POST", "/api/step", {"action": action})
    assert status == 200 and len(state["held"]) == 2
    status, refused = _call(server, "POST", "/api/step", {"action": action})
    assert status == 409 and "hands are full" in refused["message"], refused["message"]
    assert _without_message(refused) == _without_message(state) and refused["keyframe"] == 2


DIRECTIONS = ((-1, 0), (1, 0), (0, 1), (0, -1))


def test_a_move_puts_the_player_there_without_a_keyframe(server):
    _, state = _call(server, "GET", "/api/state")
    me = state["poses"][state["player"]]
    for dx, dy in DIRECTIONS:  # the first way the floor is free
        x, y, body = me["x"] + dx * MOVE_STEP, me["y"] + dy * MOVE_STEP, math.atan2(dy, dx)
        status, moved = _call(server, "POST", "/api/move", {"x": x, "y": y, "body": body})
        if status == 200:
            break
        assert status == 409 and _without_message(moved) == _without_message(state)
    else:
        pytest.fail(f"the player cannot move {MOVE_STEP} m any way: {moved['message']}")
    mine = moved["poses"][state["player"]]
    assert (mine["x"], mine["y"], mine["yaw"]) == pytest.approx((x, y, body), abs=1e-4)
    assert moved["keyframe"] == 1 and moved["message"] == ""
    for item in moved["held"]:  # what the player holds came along
        assert math.hypot(moved["poses"][item]["x"] - x, moved["poses"][item]["y"] - y) < 0.6
    # without a body the character faces the way it went: back where it came from
    status, back = _call(server, "POST", "/api/move", {"x": me["x"], "y": me["y"]})
    assert status == 200, back["message"]
    assert back["poses"][state["player"]]["yaw"] == pytest.approx(math.atan2(-dy, -dx), abs=1e-4)


def _furniture_in_the_room(state) -> str:
    """A furniture whose centre the player could stand at were it not there (its body inside the walls: the
    kitchen's fixtures stand with their backs to the walls, their centres 0.3 m from them)."""
    half_x, half_y = state["room"][0] / 2 - 0.3 + 1e-6, state["room"][1] / 2 - 0.3 + 1e-6
    return next(n["id"] for n in state["nodes"] if n["kind"] == "furniture"
                and abs(state["poses"][n["id"]]["x"]) <= half_x and abs(state["poses"][n["id"]]["y"]) <= half_y)


@pytest.mark.parametrize("where, expected", [
    (lambda s, f: (s["poses"][f]["x"], s["poses"][f]["y"]), "would bump into {furniture}"),
    (lambda s, f: (10.0, 0.0), "outside the kitchen"),
])
def test_a_blocked_move_is_refused_and_the_player_stays(unchanged, where, expected):
    _, before = _call(unchanged, "GET", "/api/state")
    furniture = _furniture_in_the_room(before)
    status, state = _call(unchanged, "POST", "/api/move", dict(zip("xy", where(before, furniture), strict=True)))
    assert status == 409 and expected.format(furniture=furniture) in state["message"], state["message"]
    assert _without_message(state) == _without_message(before)


@pytest.mark.parametrize("path, raw, expected", [
    ("/api/step", b"{not json", "not JSON"),
    ("/api/step", b"[0]", "must be a JSON object"),
    ("/api/step", b"{}", "one of the two"),
    ("/api/step", b'{"index": 0, "action": {"verb": "wait"}}', "one of the two"),
    ("/api/step", b'{"index": "0"}', '"index" must be a whole number'),
    ("/api/step", b'{"index": true}', '"index" must be a whole number'),
    ("/api/step", b'{"action": "wait"}', '"action" must be an object'),
    ("/api/step", b'{"action": {"verb": 3}}', 'an action is an object with a "verb"'),
    ("/api/step", b'{"action": {"verb": "wait", "speed": "fast"}}', "unknown action field 'speed'"),
    ("/api/step", b'{"steps": 3}', "unknown field 'steps'"),
    ("/api/move", b'{"x": 0}', "'y' must be a finite number"),
    ("/api/move", b'{"x": "left", "y": 0}', "'x' must be a finite number"),
    ("/api/move", b'{"x": NaN, "y": 0}', "not JSON"),
    ("/api/move", b'{"x": 1e999, "y": 0}', "too large to be finite"),
    ("/api/move", b'{"x": 0, "y": 0, "z": 1}', "unknown field 'z'"),
    ("/api/move", b"\xff\xfe", "not JSON"),
])
def test_a_malformed_request_is_400_with_a_message(unchanged, path, raw, expected):
    pose = unchanged.session.player_pose
    status, answer = _call(unchanged, "POST", path, raw=raw)
    assert status == 400
    assert expected in answer["message"], answer["message"]
    assert len(unchanged.session.keyframes) == 1 and unchanged.session.player_pose == pose


def test_what_the_server_does_not_take(unchanged):
    status, answer = _call(unchanged, "GET", "/api/nothing")
    assert status == 404 and "/api/nothing" in answer["message"]
    status, answer = _call(unchanged, "POST", "/api/nothing", {"index": 0})
    assert status == 404
    # a form another site's page could post: not JSON, not taken
    status, answer = _call(unchanged, "POST", "/api/step", raw=b'{"index": 0}', headers={"Content-Type": "text/plain"})
    assert status == 415 and "application/json" in answer["message"]
    # a page from another name resolving to 127.0.0.1 (DNS rebinding)
    status, answer = _call(unchanged, "GET", "/api/state", headers={"Host": "attacker.example:80"})
    assert status == 403
    # a body too long, or of no stated length: refused from the headers alone (none is sent here)
    for length, expected, said in ((str(MAX_BODY + 1), 413, "at most"), (None, 411, "needs a Content-Length")):
        connection = http.client.HTTPConnection(*unchanged.server_address[:2], timeout=30)
        connection.putrequest("POST", "/api/step")
        connection.putheader("Content-Type", "application/json")
        if length is not None:
            connection.putheader("Content-Length", length)
        connection.endheaders()
        response = connection.getresponse()
        assert response.status == expected and said in json.loads(response.read())["message"]
        connection.close()
    assert len(unchanged.session.keyframes) == 1


def test_the_page_and_its_script_are_served_and_self_contained(unchanged):
    connection = http.client.HTTPConnection(*unchanged.server_address[:2], timeout=30)
    try:
        for path, kind in (("/", "text/html"), ("/play.js", "text/javascript")):
            connection.request("GET", path)
            response = connection.getresponse()
            text = response.read().decode("utf-8")
            assert response.status == 200 and response.getheader("Content-Type").startswith(kind)
            # the one http URL in either is SVG's namespace, a name rather than anything fetched
            assert set(re.findall(r"https?://[^\s\"'`]+", text)) <= {"http://www.w3.org/2000/svg"}, path
            if path == "/":
                policy = response.getheader("Content-Security-Policy")
                assert "default-src 'none'" in policy and "connect-src 'self'" in policy
                assert '<script src="/play.js"></script>' in text
    finally:
        connection.close()


def test_a_real_scene_marks_its_instances_real():
    from app.scene import read_scene

    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    scene = read_scene(ROOT / "examples" / "scenes" / "restaurant-corner.json", spec)
    served = _serve(Session(load_model(ROOT / "generator" / "models" / "venues.pt"), spec, "serve food", scene=scene))
    try:
        _, state = _call(served, "GET", "/api/state")
        assert {n["id"] for n in state["nodes"] if n.get("real")} == set(scene.ids)
        assert state["player"] not in scene.ids
        for node_id, pose in scene.poses().items():  # where they were measured
            assert state["poses"][node_id]["x"] == pytest.approx(pose.position[0], abs=1e-4)
    finally:
        served.shutdown()
        served.server_close()


# -- the command -----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_snippet_play_serves_until_ctrl_c_and_exits_0(stop):
    process = subprocess.Popen([sys.executable, "-m", "app", "play", "--activity", LABEL, "--port", "0"],
                               cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = process.stdout.readline()  # printed once the page is served
        match = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        assert match, (line, process.stderr.read() if process.poll() is not None else "")
        connection = http.client.HTTPConnection("127.0.0.1", int(match.group(1)), timeout=30)
        connection.request("GET", "/api/state")
        state = json.loads(connection.getresponse().read())
        connection.close()
        assert state["label"] == LABEL and state["keyframe"] == 1
        process.send_signal(stop)
        _, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, err
    assert "Traceback" not in err and "stopped after 1 keyframes" in err
    assert "loading the generator" in err and "starting 'cook onion soup' in the kitchen" in err


@pytest.mark.parametrize("argv, expected", [
    (["--activity", LABEL, "--venue", "moon"], "unknown venue 'moon'"),
    (["--activity", "juggle"], "unknown activity 'juggle'"),
    (["--activity", LABEL, "--scene", "no-such-room.json"], "no-such-room.json"),
    (["--activity", LABEL, "--player", "nobody"], "the player 'nobody' is not a character of the first keyframe"),
])
def test_bad_input_is_one_message_and_exit_2(argv, expected, capsys):
    assert main(["play", *argv]) == 2
    lines = capsys.readouterr().err.splitlines()
    errors = [line for line in lines if line.startswith("error: ")]
    assert len(errors) == 1 and lines[-1] == errors[0] and expected in errors[0], lines  # after the progress lines
    assert not any("Traceback" in line for line in lines)


def test_a_bad_port_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["play", "--activity", LABEL, "--port", "70000"])
    assert exit_.value.code == 2 and "a port is 0 to 65535" in capsys.readouterr().err


def test_a_port_in_use_is_one_message(capsys):
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    try:
        assert main(["play", "--activity", LABEL, "--port", str(taken.getsockname()[1])]) == 2
    finally:
        taken.close()
    assert "error: cannot listen on 127.0.0.1:" in capsys.readouterr().err


# -- the page in headless Chromium -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    yield from headless_chromium("snippet-play-chromium-", ("--window-size=1280,900",), script_timeout=30)


def _wait(driver, script: str, what: str, seconds: float = 20) -> None:
    deadline = time.monotonic() + seconds
    while not driver.execute_script(script):
        assert time.monotonic() < deadline, (what, driver.get_log("browser"))
        time.sleep(0.03)


def _idle(driver) -> None:
    _wait(driver, "return window.snippetPlay && snippetPlay.idle()", "the page's requests to finish")


def _drawn_player(driver) -> tuple[float, float, float, float]:
    canvas = driver.find_element("id", "view")
    return tuple(float(canvas.get_attribute(f"data-player-{k}")) for k in ("x", "y", "px", "py"))


KEYS = {(-1, 0): ("ARROW_LEFT", "d"), (1, 0): ("ARROW_RIGHT", "a"), (0, 1): ("ARROW_UP", "s"),
        (0, -1): ("ARROW_DOWN", "w")}  # a direction: its arrow key, and the WASD key of the way back


def test_the_page_plays(browser, server, kitchen):
    from selenium.webdriver.common.keys import Keys

    driver = browser
    driver.get(server.url)
    _wait(driver, "return document.body.dataset.ready === '1'", "the page to load")
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert errors == [], errors
    session = server.session
    assert driver.find_element("id", "keyframe").text == "1"
    assert driver.find_element("id", "player").text == session.player
    drawn = driver.execute_script("return snippetPlay.graphNodes()")
    assert sorted(drawn) == sorted(n.id for n in session.keyframe.nodes)
    assert driver.execute_script("return snippetPlay.newNodes()") == []  # nothing is new in the first keyframe

    # the keyboard: two presses of an arrow, then two of the WASD key the other way; the character turns the way
    # it goes. The way is one a copy of the session (same seed) can go, so that none of the presses is refused.
    model, spec, seed = kitchen
    probe = Session(model, spec, LABEL, seed=seed)
    x0, y0, px0, py0 = _drawn_player(driver)
    assert (x0, y0) == pytest.approx(session.player_pose.position[:2], abs=1e-3)

    def free(direction) -> bool:
        try:
            for k in (1, 2):
                probe.move(x0 + k * direction[0] * MOVE_STEP, y0 + k * direction[1] * MOVE_STEP)
        except IllegalAction:  # blocked that way
            return False
        return True

    (dx, dy), (arrow, back) = next((d, keys) for d, keys in KEYS.items() if free(d))
    canvas = driver.find_element("id", "view")
    canvas.send_keys(getattr(Keys, arrow), getattr(Keys, arrow))
    _idle(driver)
    x1, y1, px1, py1 = _drawn_player(driver)
    assert (x1, y1) == pytest.approx((x0 + 2 * dx * MOVE_STEP, y0 + 2 * dy * MOVE_STEP), abs=1e-3)
    scale = math.hypot(px1 - px0, py1 - py0) / (2 * MOVE_STEP)  # pixels per metre: drawn where it is
    assert scale > 20 and (px1 - px0) * dx >= 0 and (py1 - py0) * dy <= 0  # the canvas's y grows downwards
    assert tuple(session.player_pose.position[:2]) == pytest.approx((x1, y1), abs=1e-3)
    assert session.player_pose.body == pytest.approx(math.atan2(dy, dx), abs=1e-6)
    canvas.send_keys(back, back)
    _idle(driver)
    assert _drawn_player(driver)[:2] == pytest.approx((x0, y0), abs=1e-3)
    assert session.player_pose.body == pytest.approx(math.atan2(-dy, -dx), abs=1e-6)
    assert len(session.keyframes) == 1  # moves make no keyframe

    # the mouse: get an item (a new node, drawn as new in the graph), then the first action offered, then wait
    for k, verb in enumerate(("get", None, "wait"), start=2):
        before = {n.id for n in session.keyframe.nodes}
        selector = f"#actions button[data-verb='{verb}']" if verb else "#actions button"
        driver.find_element("css selector", selector).click()
        _wait(driver, f"return document.body.dataset.keyframe === '{k}'", f"keyframe {k}")
        _idle(driver)
        assert driver.find_element("id", "keyframe").text == str(k)
        now = [n.id for n in session.keyframe.nodes]
        assert sorted(driver.execute_script("return snippetPlay.graphNodes()")) == sorted(now)
        assert sorted(driver.execute_script("return snippetPlay.newNodes()")) == sorted(set(now) - before)
        if verb == "get":
            assert len(set(now) - before) == 1
        assert driver.find_element("id", "last").get_attribute("data-total") == str(session.steps[-1].total)
        assert [b.text for b in driver.find_elements("css selector", "#actions button")][-1].startswith("wait")
    assert len(session.keyframes) == 4
    assert [li.text for li in driver.find_elements("css selector", "#history li")] == keyframe_lines(session.keyframes)
    assert "constraints met" in driver.find_element("id", "last").text

    # walking down into the wall (or into something on the way): refused, said on the page, the player stays in
    message = driver.find_element("id", "message")
    for _ in range(int(server.state()["room"][1] / MOVE_STEP) + 1):
        canvas.send_keys(Keys.ARROW_DOWN)
        _idle(driver)
        if message.get_attribute("data-refused") == "1":
            break
    assert message.get_attribute("data-refused") == "1"
    assert "outside the kitchen" in message.text or "would bump into" in message.text, message.text
    assert _drawn_player(driver)[1] >= -server.state()["room"][1] / 2

    # an action the session refuses: the message, and no new keyframe
    driver.execute_async_script("snippetPlay.act({verb: 'pick up', item: 'ghost-99'}).then(arguments[0])")
    _idle(driver)
    assert "there is no 'ghost-99' in the kitchen now" in message.text
    assert message.get_attribute("data-refused") == "1"
    assert driver.find_element("id", "keyframe").text == "4" and len(session.keyframes) == 4
    # and it goes on: a move that is possible (back up, or sideways when the wall is close above) clears it
    for key in (Keys.ARROW_UP, Keys.ARROW_LEFT, Keys.ARROW_RIGHT):
        canvas.send_keys(key)
        _idle(driver)
        if message.get_attribute("data-refused") == "":
            break
    assert message.get_attribute("data-refused") == "", (message.text, session.player_pose)
    # the refusals are 409 answers, which Chromium logs as failed loads; nothing else went wrong
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE" and "409" not in e["message"]]
    assert errors == [], errors
