"""The browser viewer: a self-contained page (no network: three.js and the data inlined), driven in headless
Chromium — it loads without console errors, the 3D canvas is not blank, scrubbing moves an instance to where
the animation has it, the graph panel follows the keyframes — and `snippet view` handles bad input."""

import base64
import io
import json
import re
import time
from pathlib import Path

import numpy as np
import pytest
from chromium import headless_chromium

from app.animation import animate
from app.cli import main
from app.export import skeleton, viewer
from dsl.spec import load_spec
from snippet.errors import UserError
from snippet.io import read_snippet, write_snippet

ROOT = Path(__file__).resolve().parent.parent
POSED = ROOT / "tests" / "data" / "serve-food-posed.json"


@pytest.fixture(scope="module")
def serve_food():
    """examples/serve-food.json as instantiated (`snippet instantiate ... --seed 0`); plate2 comes in keyframe 4."""
    spec = load_spec("specs/restaurant.yaml")
    snippet = read_snippet(POSED)
    return snippet, spec, animate(snippet, spec)


@pytest.fixture(scope="module")
def page(serve_food, tmp_path_factory):
    snippet, spec, animation = serve_food
    path = tmp_path_factory.mktemp("viewer") / "serve-food.html"
    path.write_text(viewer.render_html(snippet, spec, animation), encoding="utf-8")
    return path


# -- the page without a browser -----------------------------------------------------------------------------


def _embedded(html: str) -> dict:
    match = re.search(r'<script type="application/json" id="snippet-data">(.*?)</script>', html, re.S)
    return json.loads(match.group(1))


def test_the_page_is_self_contained(page):
    html = page.read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)=["']?(https?:)?//""", html)  # nothing fetched from elsewhere
    assert "http://" not in html.replace("http://www.w3.org/2000/svg", "")
    imports = json.loads(re.search(r'<script type="importmap">(.*?)</script>', html, re.S).group(1))["imports"]
    assert set(imports) == {"three", "three/core"}
    module = base64.b64decode(imports["three"].split(",", 1)[1]).decode()
    assert "from 'three/core'" in module and "./three.core.js" not in module
    three = viewer.find_three()
    assert module.count("\n") == (three / "build" / "three.module.js").read_text().count("\n")
    assert html.count("<script") == html.count("</script>") == 3  # importmap, data, the viewer


def test_the_data_carries_the_animation_and_the_keyframe_graphs(serve_food, page):
    snippet, spec, animation = serve_food
    data = _embedded(page.read_text(encoding="utf-8"))
    assert data["label"] == snippet.label and data["venue"] == "restaurant"
    assert len(data["times"]) == len(animation.times)
    np.testing.assert_allclose(data["keyframeTimes"], animation.keyframe_times, atol=1e-4)
    assert [i["id"] for i in data["instances"]] == list(animation.tracks)
    plate = next(i for i in data["instances"] if i["id"] == "plate2")
    assert plate["visible"] == [int(v) for v in animation.tracks["plate2"].visible]
    assert len(data["keyframes"]) == len(snippet.keyframes)
    assert {n["id"] for n in data["keyframes"][0]["nodes"]} == {n.id for n in snippet.keyframes[0].nodes}
    assert set(data["edgeColours"]) == {e for e, c in spec.edges.items() if not c.is_self}
    assert data["categories"]["table"]["kind"] == "furniture"


def test_same_snippet_same_page(serve_food, page):
    snippet, spec, animation = serve_food
    assert viewer.render_html(snippet, spec, animation) == page.read_text(encoding="utf-8")


def test_a_less_than_sign_in_the_data_cannot_end_the_script(serve_food):
    snippet, spec, animation = serve_food
    from dataclasses import replace

    html = viewer.render_html(replace(snippet, label="</script><b>x"), spec, animation)
    assert _embedded(html)["label"] == "</script><b>x"
    assert "<title></script>" not in html


def _page_as_json_dumps_writes_it(snippet, spec, animation) -> str:
    """The page as it was put together before its data's floats were written by viewer._Floats: one json.dumps of
    the plain data, and one replace after another."""
    data = viewer.viewer_data(snippet, spec, animation)
    text = viewer.resources.files("app.export").joinpath("viewer.js").read_text(encoding="utf-8")
    if "outline" in data:
        text += "\n" + viewer.resources.files("app.export").joinpath("outline.js").read_text(encoding="utf-8")
    title = f"{snippet.label} ({snippet.venue})".replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return (viewer._PAGE.replace("@TITLE@", title)
            .replace("@IMPORTMAP@", json.dumps(viewer.three_import_map(), separators=(",", ":")))
            .replace("@VIEWER@", text)
            .replace("@DATA@", json.dumps(data, separators=(",", ":"), ensure_ascii=False,
                                          allow_nan=False).replace("<", "\\u003c")))


@pytest.mark.parametrize("label", ["serve food", "</script><b>x", "@DATA@ and @VIEWER@", "ünïcödé \u2028 \x00"])
def test_the_page_is_the_bytes_json_dumps_writes(serve_food, label):
    """The page's data written by viewer._json (each distinct float repr-ed once) is json.dumps's, byte for byte,
    whatever the label (one that names the page's placeholders is put in as the replaces put it)."""
    from dataclasses import replace

    snippet, spec, animation = serve_food
    snippet = replace(snippet, label=label)
    assert viewer.render_html(snippet, spec, animation) == _page_as_json_dumps_writes_it(snippet, spec, animation)
    floats = viewer._Floats(np.array([0.1, 1e-4, 123456.7891, 1e20, 0.0, 5.0] * 100))
    assert floats.json() == json.dumps(floats.tolist(), separators=(",", ":"))
    with pytest.raises(ValueError, match="not JSON compliant"):
        viewer._Floats(np.array([0.0, np.nan] * 200)).json()


def test_missing_three_is_one_clear_message(monkeypatch, tmp_path):
    monkeypatch.setattr(viewer, "ROOT", tmp_path)
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv(viewer.THREE_ENV, raising=False)
    with pytest.raises(UserError, match=r"three.js is not installed .*make install"):
        viewer.find_three()
    monkeypatch.setenv(viewer.THREE_ENV, str(ROOT / "node_modules" / "three"))
    assert viewer.find_three() == ROOT / "node_modules" / "three"


def test_view_command_without_three_exits_2_and_writes_nothing(serve_food, tmp_path, monkeypatch, capsys):
    snippet, _, _ = serve_food
    write_snippet(snippet, tmp_path / "s.json")
    monkeypatch.setattr(viewer, "ROOT", tmp_path)
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv(viewer.THREE_ENV, raising=False)
    assert main(["view", str(tmp_path / "s.json"), "-o", str(tmp_path / "v.html")]) == 2
    assert "three.js is not installed" in capsys.readouterr().err
    assert not (tmp_path / "v.html").exists()


@pytest.mark.parametrize("problem, expected", [
    ("no poses", "has no poses"),
    ("other venue", "venue 'restaurant'"),
    ("folder", "is a folder"),
])
def test_view_bad_input_is_one_message_and_exit_2(serve_food, tmp_path, capsys, problem, expected):
    snippet, _, _ = serve_food
    source = tmp_path / "s.json"
    write_snippet(snippet, source)
    out, extra = tmp_path / "v.html", []
    if problem == "no poses":
        source = ROOT / "examples" / "serve-food.json"
    elif problem == "other venue":
        extra = ["--spec", "specs/kitchen.yaml"]
    else:
        out = tmp_path
    code = main(["view", str(source), "-o", str(out), *extra])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: ") and expected in err and "Traceback" not in err, err
    assert not (tmp_path / "v.html").exists()


def test_view_command_defaults_to_the_shipped_spec(serve_food, tmp_path, capsys):
    snippet, _, _ = serve_food
    write_snippet(snippet, tmp_path / "s.json")
    assert main(["view", str(tmp_path / "s.json"), "-o", str(tmp_path / "v.html")]) == 0
    assert "wrote" in capsys.readouterr().out
    assert _embedded((tmp_path / "v.html").read_text(encoding="utf-8"))["label"] == snippet.label


# -- in headless Chromium ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    # WebGL on the CPU (SwiftShader): without this flag Chromium warns that its automatic fallback is deprecated
    yield from headless_chromium("snippet-viewer-chromium-", ("--enable-unsafe-swiftshader", "--window-size=1200,760"))


@pytest.fixture(scope="module")
def loaded(browser, page):
    """The page opened from a file:// URL (as a user opens it), ready, with the console messages of its loading."""
    browser.get(page.as_uri())
    deadline = time.monotonic() + 15
    while not browser.execute_script("return !!(document.body && document.body.dataset.ready)"):
        assert time.monotonic() < deadline, browser.get_log("browser")
        time.sleep(0.05)
    return browser, browser.get_log("browser")


def test_page_loads_without_console_errors(loaded):
    driver, log = loaded
    errors = [entry for entry in log if entry["level"] == "SEVERE"]
    assert errors == [], errors
    assert driver.execute_script("return window.snippetViewer.webgl") is True
    assert driver.title == "serve food (restaurant)"


def test_the_walls_stand_around_the_room_with_a_gap_at_the_door(loaded):
    driver, _ = loaded
    walls = np.array(driver.execute_script("return snippetViewer.walls()"))
    assert len(walls) == 5  # four walls, the south one in two pieces either side of the front door
    x0, y0, z0, x1, y1, z1 = walls.T
    assert np.allclose(z0, 0.0) and np.allclose(z1, 1.0)
    hx, hy = 4.0, 3.0  # the restaurant is 8 x 6 m
    outside = (x1 <= -hx + 1e-4) | (x0 >= hx - 1e-4) | (y1 <= -hy + 1e-4) | (y0 >= hy - 1e-4)
    assert outside.all()  # every piece stands outside the floor
    south = walls[y1 <= -hy + 1e-4]
    assert len(south) == 2 and sorted(np.round([south[:, 3].min(), south[:, 0].max()], 4)) == [-0.5, 0.5]


def _canvas_pixels(driver) -> np.ndarray:
    from PIL import Image

    canvas = driver.find_element("css selector", "#view canvas")
    image = Image.open(io.BytesIO(canvas.screenshot_as_png)).convert("RGB")
    return np.asarray(image)


def test_canvas_is_not_blank(loaded):
    driver, _ = loaded
    driver.execute_script("window.snippetViewer.seek(0)")
    pixels = _canvas_pixels(driver).astype(int)
    background = np.array([0xdf, 0xe3, 0xe8])
    assert pixels.shape[0] > 200 and pixels.shape[1] > 300
    non_background = (np.abs(pixels - background).sum(axis=2) > 30).mean()
    colours = len(np.unique(pixels.reshape(-1, 3), axis=0))
    assert non_background > 0.2, non_background  # the floor and the instances cover much of the view
    assert colours > 200, colours  # shaded meshes, not a flat fill
    blue = ((pixels[..., 2] > pixels[..., 0] + 60) & (pixels[..., 2] > 120)).sum()
    assert blue > 200, blue  # the characters (blue) are drawn


def test_scrubbing_moves_an_instance_to_where_the_animation_has_it(loaded, serve_food):
    driver, _ = loaded
    _, _, animation = serve_food
    mover = max(animation.tracks, key=lambda i: np.ptp(animation.tracks[i].positions[:, :2], axis=0).sum())
    k = animation.keyframe_frames
    t0, t1 = float(animation.keyframe_times[0]), float(animation.times[(k[0] + k[1]) // 2 + 10])
    before = driver.execute_script(f"window.snippetViewer.seek({t0}); return snippetViewer.instancePosition('{mover}')")
    first = _canvas_pixels(driver)
    # drag the timeline slider itself, like a user: set its value and fire its input event
    driver.execute_script(f"""const s = document.getElementById('timeline'); s.value = '{t1}';
                              s.dispatchEvent(new Event('input', {{bubbles: true}}));""")
    after = driver.execute_script(f"return snippetViewer.instancePosition('{mover}')")
    assert driver.execute_script("return snippetViewer.time()") == pytest.approx(t1, abs=0.01)
    assert np.linalg.norm(np.subtract(after, before)[:2]) > 0.05, (mover, before, after)
    expected = animation.at(t1)[mover].position
    np.testing.assert_allclose(after, expected, atol=2e-3)
    np.testing.assert_allclose(before, animation.at(t0)[mover].position, atol=2e-3)
    assert (np.abs(_canvas_pixels(driver).astype(int) - first.astype(int)).sum(axis=2) > 30).sum() > 50  # redrawn


def test_the_graph_panel_follows_the_keyframes(loaded, serve_food):
    driver, _ = loaded
    snippet, _, animation = serve_food
    for k in (0, 3, len(snippet.keyframes) - 1):
        t = float(animation.keyframe_times[k])
        nodes = driver.execute_script(f"snippetViewer.seek({t}); return snippetViewer.graphNodes()")
        assert driver.execute_script("return snippetViewer.keyframe()") == k
        assert sorted(nodes) == sorted(n.id for n in snippet.keyframes[k].nodes)
        title = driver.find_element("id", "keyframe-title").text
        assert title == f"keyframe {k + 1} of {len(snippet.keyframes)}"
    # plate2 is absent in the first keyframes: hidden in the view and the graph
    assert "plate2" not in snippet.keyframes[0]
    driver.execute_script("snippetViewer.seek(0)")
    assert driver.execute_script("return snippetViewer.instanceVisible('plate2')") is False


# -- the articulated figures ----------------------------------------------------------------------------------


def test_the_data_carries_each_characters_skeleton(serve_food, page):
    snippet, spec, animation = serve_food
    data = _embedded(page.read_text(encoding="utf-8"))
    motions = skeleton.motions(snippet, spec, animation)
    for inst in data["instances"]:
        if inst["kind"] != "character":
            assert "rotations" not in inst
            continue
        motion = motions[inst["id"]]
        category = data["categories"][inst["category"]]
        assert category["bones"] == list(motion.rig.bones) and category["parents"] == list(motion.rig.parents)
        joints = len(motion.rig.bones)
        assert len(inst["rotations"]) == len(animation.times) * joints * 4
        assert len(inst["root"]) == len(animation.times) * 3
        skin = category["skin"]
        assert len(skin["joints"]) == len(skin["weights"]) == len(skin["positions"]) // 3 * 4
        assert max(skin["joints"]) < joints


def _figure_joints(driver, node_id: str, t: float) -> np.ndarray:
    return np.array(driver.execute_script(f"snippetViewer.seek({t}); return snippetViewer.bones('{node_id}')"))


def test_the_figures_bones_are_where_the_skeleton_has_them(loaded, serve_food):
    """The page's three.js skeleton (its own forward kinematics of the slerped samples) against
    app.export.skeleton.world_joints at sample times and between two samples."""
    driver, _ = loaded
    snippet, spec, animation = serve_food
    motions = skeleton.motions(snippet, spec, animation)
    for node_id, motion in motions.items():
        joints = skeleton.world_joints(motion)
        names = driver.execute_script(f"return snippetViewer.boneNames('{node_id}')")
        assert names == list(motion.rig.bones)
        for i in (0, len(animation.times) // 3, len(animation.times) - 1):
            if not motion.visible[i]:
                continue
            got = _figure_joints(driver, node_id, float(animation.times[i]))
            error = np.linalg.norm(got - joints[i], axis=1).max()
            assert error < 0.01, (node_id, i, error)  # the page's data keeps 4 decimals of each quaternion
        # between two samples (a twentieth of a second apart) the slerped pose lies between theirs: where a joint
        # moves most while none moves more than 5 cm in the step (a chord and an arc differ little there)
        steps = np.linalg.norm(np.diff(joints, axis=0), axis=2).max(axis=1)
        smooth = np.flatnonzero((steps < 0.05) & motion.visible[:-1] & motion.visible[1:])
        i = int(smooth[np.argmax(steps[smooth])])
        assert steps[i] > 0.01, (node_id, steps[i])  # a step that moves
        middle = _figure_joints(driver, node_id, float(animation.times[i] + animation.times[i + 1]) / 2)
        assert np.linalg.norm(middle - (joints[i] + joints[i + 1]) / 2, axis=1).max() < 0.01


def test_the_bones_move_between_two_times(loaded, serve_food):
    driver, _ = loaded
    _, _, animation = serve_food
    walker = "waitress"  # she walks the snippet through
    k = animation.keyframe_times
    early = _figure_joints(driver, walker, float(k[0]))
    later = _figure_joints(driver, walker, float((k[1] + k[2]) / 2))
    moved = np.linalg.norm(later - early, axis=1)
    assert moved.min() > 0.05, moved  # every bone has gone somewhere
    # and the posture changed, not only the place: the bones' positions relative to the hips differ
    relative = np.linalg.norm((later - later[0]) - (early - early[0]), axis=1)
    assert relative.max() > 0.03, relative


def test_a_sitters_hips_are_at_seat_height_in_the_page(loaded, serve_food):
    driver, _ = loaded
    snippet, spec, animation = serve_food
    seat = spec.categories["chair"].seat.height
    track = animation.tracks["customer1"]
    seated = [i for i, a in enumerate(track.anchors) if a == "seat"]
    assert seated
    for i in (seated[0], seated[len(seated) // 2]):
        joints = _figure_joints(driver, "customer1", float(animation.times[i]))
        hips = joints[0]
        assert hips[2] == pytest.approx(seat, abs=0.03), hips
        box = driver.execute_script("return snippetViewer.figureBox('customer1')")
        assert box[2] == pytest.approx(0.0, abs=0.03), box  # the feet on the floor, none below it
        assert box[5] < spec.categories["customer"].height - 0.2, box  # seated: lower than standing


def test_play_advances_time(loaded):
    driver, _ = loaded
    driver.execute_script("snippetViewer.seek(0); snippetViewer.play()")
    time.sleep(0.6)
    now = driver.execute_script("const t = snippetViewer.time(); snippetViewer.pause(); return t")
    assert 0.2 < now < 3.0
    errors = [entry for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]
    assert errors == [], errors
