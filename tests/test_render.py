"""Keyframe pictures and the GIF: `snippet render` end to end, the marks drawn, bad input, determinism."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from app.animation import animate
from app.cli import main
from app.export import render
from dsl.spec import load_spec
from snippet.guard import MANIFEST
from snippet.io import read_snippet
from snippet.state import pose_row

ROOT = Path(__file__).resolve().parent.parent
WALK = ROOT / "tests" / "data" / "restaurant-walk.json"  # a waiter carries a plate around a table


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("render") / "out"
    code = main(["render", str(WALK), "-o", str(out)])
    return code, out


def _near(pixels: np.ndarray, colour: str, tolerance: int = 40) -> int:
    rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
    return int((np.abs(pixels.astype(int) - rgb).sum(axis=-1) < tolerance).sum())


def test_render_writes_keyframe_pictures_and_a_gif(rendered, capsys):
    code, out = rendered
    assert code == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [MANIFEST, "keyframe-01.png", "keyframe-02.png", "keyframe-03.png", "keyframes.png",
                     "snippet.gif"]
    single = Image.open(out / "keyframe-01.png")
    single.load()
    assert single.format == "PNG" and 800 <= single.width <= 2000 and 400 <= single.height <= 1200
    grid = Image.open(out / "keyframes.png")
    assert grid.size == (2 * single.width, 2 * single.height)  # three keyframes, two to a row


def test_the_gif_plays_the_walk_and_pauses_at_keyframes(rendered):
    _, out = rendered
    gif = Image.open(out / "snippet.gif")
    assert gif.format == "GIF" and gif.n_frames > 40
    durations, frames = [], []
    for i in range(gif.n_frames):
        gif.seek(i)
        durations.append(gif.info["duration"])
        frames.append(np.asarray(gif.convert("RGB")))
    assert max(durations) >= 900  # the still keyframe is one long frame (1 s hold)
    assert min(durations) == 100  # 10 frames a second in between
    # the waiter (blue) moves: its pixels' centre shifts from the first to the last frame
    def blue_centre(frame):
        ys, xs = np.nonzero(np.abs(frame.astype(int) - (0x2f, 0x6f, 0xd0)).sum(axis=-1) < 30)
        return xs.mean(), ys.mean()
    assert abs(blue_centre(frames[0])[0] - blue_centre(frames[-1])[0]) > 20


def test_keyframe_pictures_show_characters_blue_and_objects_red(rendered):
    _, out = rendered
    pixels = np.asarray(Image.open(out / "keyframe-01.png").convert("RGB"))
    graph, scene = pixels[:, : pixels.shape[1] // 2], pixels[:, pixels.shape[1] // 2:]
    assert _near(graph, render.CHARACTER_COLOUR) > 300  # two character nodes
    assert _near(graph, render.OBJECT_COLOUR) > 300  # three object nodes
    assert _near(scene, render.FURNITURE_FILL, 12) > 2000  # the table's footprint
    assert _near(scene, render.HEAD_COLOUR) > 20  # head directions
    # keyframe 2 adds a menu and an "above" edge: its picture differs
    other = np.asarray(Image.open(out / "keyframe-02.png").convert("RGB"))
    assert other.shape == pixels.shape and (other != pixels).any()


def test_held_items_are_tied_to_the_holder_and_seats_outlined():
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    snippet = read_snippet(WALK)
    categories = {n.id: spec.categories[n.category] for f in snippet.keyframes for n in f.nodes}
    poses = {node_id: pose_row(pose) for node_id, pose in snippet.poses[0].items()}
    attachments = {"plate1": ("waiter", "hand"), "customer1": ("chair1", "seat")}
    marks = render.scene_marks(categories, poses, attachments, {"waiter": "walking"})
    tie = [m for m in marks if m.kind == "line" and m.edge == render.ATTACH_COLOUR]
    assert len(tie) == 1
    assert np.allclose(tie[0].points, [poses["waiter"][:2], poses["plate1"][:2]])
    chair = [m for m in marks if m.kind == "polygon" and m.fill == render.FURNITURE_FILL
             and m.edge == render.CHARACTER_COLOUR]
    assert len(chair) == 1  # the occupied chair, not the table
    assert any(m.kind == "text" and m.text == "waiter: walking" for m in marks)
    assert [m.zorder for m in marks] == sorted(m.zorder for m in marks)
    free = render.scene_marks(categories, poses, {})
    assert not any(m.kind == "line" and m.edge == render.ATTACH_COLOUR for m in free)


def test_render_is_deterministic(rendered):
    _, out = rendered
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    files = render.render_files(read_snippet(WALK), spec)
    for name, data in files.items():
        assert (out / name).read_bytes() == data, name


def test_an_existing_output_folder_is_kept_without_force(tmp_path, capsys):
    data = json.loads(WALK.read_text())
    data["keyframes"], data["poses"] = data["keyframes"][:1], data["poses"][:1]  # one keyframe: quicker
    path = tmp_path / "one.json"
    path.write_text(json.dumps(data))
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    assert main(["render", str(path), "-o", str(out)]) == 2
    assert "exists" in capsys.readouterr().err and (out / "mine.txt").exists()
    # --force replaces only a folder snippet wrote: this one is the user's
    assert main(["render", str(path), "-o", str(out), "--no-gif", "--force"]) == 2
    assert "not a folder snippet wrote" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["mine.txt"] and (out / "mine.txt").read_text() == "keep me"
    ours = tmp_path / "ours"
    assert main(["render", str(path), "-o", str(ours)]) == 0
    assert main(["render", str(path), "-o", str(ours), "--no-gif", "--force"]) == 0
    assert sorted(p.name for p in ours.iterdir()) == [MANIFEST, "keyframe-01.png", "keyframes.png"]
    # no staging folder left beside them
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.json", "ours", "out"]


def test_a_file_without_poses_is_refused_with_exit_2(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["render", str(ROOT / "examples" / "take-orders.json"), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "no poses" in err and "snippet instantiate" in err
    assert "Traceback" not in err and not out.exists()


def test_an_unknown_venue_lists_the_known_ones(tmp_path, capsys):
    data = json.loads(WALK.read_text())
    data["venue"] = "moon base"
    path = tmp_path / "moon.json"
    path.write_text(json.dumps(data))
    assert main(["render", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "moon base" in err and "restaurant" in err and "kitchen" in err
    assert not (tmp_path / "out").exists()


def test_a_spec_of_another_venue_is_refused(tmp_path, capsys):
    code = main(["render", str(WALK), "-o", str(tmp_path / "out"), "--spec", str(ROOT / "specs" / "kitchen.yaml")])
    assert code == 2
    assert "venue" in capsys.readouterr().err and not (tmp_path / "out").exists()


def test_a_failed_write_leaves_no_folder(tmp_path, monkeypatch):
    written = []
    original = Path.write_bytes

    def failing(self, data):
        written.append(self.name)
        if len(written) == 2:
            raise OSError(28, "No space left on device")
        return original(self, data)

    monkeypatch.setattr(Path, "write_bytes", failing)
    with pytest.raises(render.UserError, match="No space left"):
        render.write_folder({"a.png": b"x", "b.png": b"y", "c.png": b"z"}, tmp_path / "out")
    assert list(tmp_path.iterdir()) == []


def test_the_graph_layout_and_colours_are_fixed_per_snippet_and_venue():
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    snippet = read_snippet(WALK)
    first, second = render.graph_layout(snippet), render.graph_layout(snippet)
    assert set(first) == set(snippet.instance_ids)
    assert all(np.array_equal(first[i], second[i]) for i in first)
    colours = render.edge_colours(spec)
    used = {c for f in snippet.keyframes for _, _, c in f.interactions()}
    assert len({colours[c] for c in used}) == len(used)


def test_the_gif_view_holds_every_walk():
    # the GIF's part of the room contains every visible position of the animation
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    snippet = read_snippet(WALK)
    animation = animate(snippet, spec, fps=render.GIF_FPS)
    categories = {n.id: spec.categories[n.category] for f in snippet.keyframes for n in f.nodes}
    points = np.concatenate([t.positions[t.visible, :2] for t in animation.tracks.values()])
    ids = [i for i, t in animation.tracks.items() for _ in range(int(t.visible.sum()))]
    x0, x1, y0, y1 = render.scene_bounds(spec, categories, points, ids)
    assert x0 < points[:, 0].min() and points[:, 0].max() < x1
    assert y0 < points[:, 1].min() and points[:, 1].max() < y1


def test_an_empty_keyframe_shows_the_whole_room():
    # a generator may sample a keyframe with no instances: its picture is the empty room, not a crash
    from snippet.model import CharacterPose, KeyframeDescription, ObjectPose, Snippet

    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    frames = (KeyframeDescription.build([]), KeyframeDescription.build([("t", "table"), ("w", "waiter")]))
    poses = ({}, {"t": ObjectPose((0.0, 0.0, 0.0), 0.0), "w": CharacterPose((1.0, 0.0, 0.0), 3.14, 0.0)})
    files = render.render_files(Snippet("serve food", "restaurant", frames, poses), spec)
    assert sorted(files) == ["keyframe-01.png", "keyframe-02.png", "keyframes.png", "snippet.gif"]
    hx, hy = spec.room_size[0] / 2 + 0.1, spec.room_size[1] / 2 + 0.1
    assert render.scene_bounds(spec, spec.categories, np.zeros((0, 2)), []) == (-hx, hx, -hy, hy)


# -- drawn in parts, the same pixels -----------------------------------------------------------------------------


def test_a_picture_drawn_in_two_steps_is_the_picture_drawn_at_once():
    """The descriptions' tiles first (as the run's drawing process paints them, before the poses), the scenes'
    later: the pixels of each picture painted in one go, whichever pictures are painted (and a changed scene
    shows: the comparison can fail)."""
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    snippet = read_snippet(WALK)
    animation = animate(snippet, spec, fps=render.GIF_FPS)
    pictures = render.KeyframePictures(snippet, spec)
    pictures.draw_descriptions()  # all descriptions first, as the run's drawing process does
    images = pictures.images(snippet, animation)
    at_once = [render.keyframe_images(snippet, spec, animation, [k])[0] for k in range(len(snippet.keyframes))]
    for k, (image, whole) in enumerate(zip(images, at_once, strict=True)):
        assert np.array_equal(np.asarray(image), np.asarray(whole)), k
    assert not np.array_equal(np.asarray(images[0]), np.asarray(images[-1]))


def test_gif_frames_painted_with_palette_indices_are_those_painted_with_colour_names(monkeypatch):
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    snippet = read_snippet(WALK)
    animation = animate(snippet, spec, fps=render.GIF_FPS)
    fast = render.gif_frames(snippet, spec, animation)
    assert any(a is b for a, b in itertools.pairwise(fast)), "a held keyframe's frames are one frame, painted once"
    monkeypatch.setattr(render.PilPainter, "inks", lambda self, image: None)
    plain = render.gif_frames(snippet, spec, animation)
    assert [f.tobytes() for f in fast] == [f.tobytes() for f in plain]
    assert [f.getpalette() for f in fast] == [f.getpalette() for f in plain]
    assert render.gif_bytes(fast, render.GIF_FPS) == render.gif_bytes(plain, render.GIF_FPS)


def test_gif_frames_painted_with_kept_text_bitmaps_are_those_pil_draws_each_time(monkeypatch):
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    snippet = read_snippet(WALK)
    animation = animate(snippet, spec, fps=render.GIF_FPS)
    kept = render.gif_frames(snippet, spec, animation)
    monkeypatch.setattr(render.PilPainter, "text", lambda self, draw, at, text, size, anchor, fill: draw.text(
        at, text, fill=fill, font=self.font(size), anchor=anchor))
    monkeypatch.setattr(render.PilPainter, "textbbox", lambda self, draw, at, text, size, anchor: draw.textbbox(
        at, text, font=self.font(size), anchor=anchor))
    plain = render.gif_frames(snippet, spec, animation)
    assert [f.tobytes() for f in kept] == [f.tobytes() for f in plain]
    assert render.gif_bytes(kept, render.GIF_FPS) == render.gif_bytes(plain, render.GIF_FPS)


def test_a_kept_text_bitmap_sets_the_pixels_pil_sets_at_any_offset():
    from matplotlib import font_manager
    from PIL import ImageDraw

    font = str(font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans")))
    painter = render.PilPainter(np.zeros(2), np.array([1.0, 0.0]), np.array([0.0, -1.0]), 100, font)
    places = [(40.25, 30.5), (40.75, 30.0), (40.25, 30.5), (-3.6, 12.2), (55.0, -2.3), (118.9, 60.49)]
    for text, anchor, fill in [("customer-28: eating", "mb", 3), ("plate-30", "mt", 5), ("two\nlines", "la", 3),
                               ("by name", "mm", "#2f6fd0")]:
        ours, theirs = (Image.new("P", (120, 60), 0) for _ in range(2))
        for image in (ours, theirs):
            image.putpalette([v for i in range(256) for v in (i, 255 - i, (7 * i) % 256)])
        for at in places:
            draw = ImageDraw.Draw(ours)
            assert painter.textbbox(draw, at, text, 6.5, anchor) == draw.textbbox(
                at, text, font=painter.font(6.5), anchor=anchor)
            painter.text(draw, at, text, 6.5, anchor, fill)
            ImageDraw.Draw(theirs).text(at, text, fill=fill, font=painter.font(6.5), anchor=anchor)
        assert ours.tobytes() == theirs.tobytes() and ours.getpalette() == theirs.getpalette(), text
        assert np.asarray(ours).any()
    assert any(key[0] == "customer-28: eating" for key in painter.stamps)  # kept, and used again at (40.25, 30.5)
