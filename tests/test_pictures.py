"""The keyframe pictures painted with PIL (app/export/pictures.py), checked against the geometry they show, and
the GIF shared out between two processes (app/export/frames.py: gif_split, gif_tail, gif_join)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from app.animation import animate
from app.export import frames, pictures, render
from dsl.spec import load_spec
from snippet.io import read_snippet

ROOT = Path(__file__).resolve().parent.parent
WALK = ROOT / "tests" / "data" / "restaurant-walk.json"  # a waiter carries a plate around a table


@pytest.fixture(scope="module")
def drawn():
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    snippet = read_snippet(WALK)
    animation = animate(snippet, spec, fps=frames.GIF_FPS)
    images = pictures.keyframe_images(snippet, spec, animation)
    return spec, snippet, animation, [np.asarray(image).astype(int) for image in images]


def _rgb(colour: str) -> np.ndarray:
    return np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])


def _share(pixels: np.ndarray, colour: str, tolerance: int = 30) -> float:
    """The share of ``pixels`` within ``tolerance`` (summed over the channels) of ``colour``."""
    return float((np.abs(pixels - _rgb(colour)).sum(axis=-1) < tolerance).mean())


def _disk(image: np.ndarray, centre, radius: float) -> np.ndarray:
    """The pixels of ``image`` within ``radius`` of ``centre`` (x, y in pixels)."""
    ys, xs = np.mgrid[: image.shape[0], : image.shape[1]]
    return image[(xs + 0.5 - centre[0]) ** 2 + (ys + 0.5 - centre[1]) ** 2 <= radius ** 2]


def test_a_picture_is_the_papers_figure_size_and_the_same_each_time(drawn):
    spec, snippet, animation, images = drawn
    assert all(image.shape == (pictures.SIZE[1], pictures.SIZE[0], 3) for image in images)
    again = pictures.keyframe_images(snippet, spec, animation, [1])[0]
    assert np.array_equal(np.asarray(again), images[1])
    assert not np.array_equal(images[0], images[1])  # keyframe 2 adds a menu and an edge


def test_every_node_of_the_graph_is_painted_where_the_layout_puts_it_in_its_kind_s_colour(drawn):
    spec, snippet, _, images = drawn
    layout = pictures.graph_layout(snippet)
    spots = np.array(list(layout.values()))
    lo, hi = spots.min(0), spots.max(0)
    pad = 0.3 + 0.1 * float(np.max(hi - lo))  # the axes' limits: the layout with a margin
    left, top, right, bottom = pictures.GRAPH_BOX
    radius = math.sqrt(260) / 2 * pictures.DPI / 72  # a marker 16.1 points across, as matplotlib's scatter
    for k, frame in enumerate(snippet.keyframes):
        for node in frame.nodes:
            x, y = layout[node.id]
            centre = (left + (x - lo[0] + pad) / (hi[0] - lo[0] + 2 * pad) * (right - left),
                      bottom - (y - lo[1] + pad) / (hi[1] - lo[1] + 2 * pad) * (bottom - top))
            colour = pictures.CHARACTER_COLOUR if spec.categories[node.category].is_character \
                else pictures.OBJECT_COLOUR
            assert _share(_disk(images[k], centre, 0.6 * radius), colour) > 0.9, (k, node.id)
            ring = _disk(images[k], centre, 1.6 * radius)  # the marker is no bigger than the scatter's
            assert _share(ring, colour) < 0.6, (k, node.id)


def test_each_interaction_is_an_arc_in_its_category_s_colour(drawn):
    spec, snippet, _, images = drawn
    layout = pictures.graph_layout(snippet)
    colours = pictures.edge_colours(spec)
    spots = np.array(list(layout.values()))
    lo, hi = spots.min(0), spots.max(0)
    pad = 0.3 + 0.1 * float(np.max(hi - lo))
    left, top, right, bottom = pictures.GRAPH_BOX

    def pixel(point):
        return np.array([left + (point[0] - lo[0] + pad) / (hi[0] - lo[0] + 2 * pad) * (right - left),
                         bottom - (point[1] - lo[1] + pad) / (hi[1] - lo[1] + 2 * pad) * (bottom - top)])

    checked = 0
    for k, frame in enumerate(snippet.keyframes):
        pairs: dict = {}
        for u, v, category in frame.interactions():
            pairs.setdefault((u, v), []).append(category)
        for (u, v), names in pairs.items():
            a, b = pixel(layout[u]), pixel(layout[v])
            chord = b - a
            # matplotlib's arc3 of rad 0.12: the curve's middle a quarter of the way to its control point, which
            # lies 0.12 chords off the chord's middle, to the chord's left in a picture's rows-down pixels
            middle = (a + b) / 2 + 0.5 * 0.12 * np.array([-chord[1], chord[0]])
            assert _share(_disk(images[k], middle, 2.5), colours[names[0]], 60) > 0.2, (k, u, v, names[0])
            checked += 1
    assert checked >= 4


def test_the_scene_shows_each_instance_at_its_pose_inside_a_framed_axes(drawn):
    spec, snippet, _, images = drawn
    categories = {n.id: spec.categories[n.category] for f in snippet.keyframes for n in f.nodes}
    for k, poses in enumerate(snippet.poses):
        bounds = pictures.scene_bounds(spec, categories, np.array([p.position[:2] for p in poses.values()]),
                                       list(poses))
        (left, top, right, bottom), scale = pictures.scene_axes(bounds)
        # equal aspect: a metre is as many pixels either way, and the axes hold the bounds inside the scene's box
        assert right - left == pytest.approx((bounds[1] - bounds[0]) * scale)
        assert bottom - top == pytest.approx((bounds[3] - bounds[2]) * scale)
        box = pictures.SCENE_BOX
        assert box[0] - 1e-6 <= left and right <= box[2] + 1e-6 and box[1] - 1e-6 <= top and bottom <= box[3] + 1e-6
        image = images[k]
        # the frame: dark along its four sides
        rows, columns = (int(round(top)), int(round(bottom)) - 1), (int(round(left)), int(round(right)) - 1)
        inner_columns, inner_rows = slice(columns[0] + 5, columns[1] - 5), slice(rows[0] + 5, rows[1] - 5)
        for row in rows:
            assert max(_share(image[r, inner_columns], "#000000", 150) for r in range(row - 1, row + 2)) > 0.9, k
        for column in columns:
            assert max(_share(image[inner_rows, c], "#000000", 150) for c in range(column - 1, column + 2)) > 0.9, k
        for node_id, pose in poses.items():
            category = categories[node_id]
            x, y = pose.position[:2]
            centre = (left + (x - bounds[0]) * scale, bottom - (y - bounds[2]) * scale)
            if category.is_character:
                # the body's disk, the character's blue (its head's disk and gaze in the middle, the label above)
                behind = centre[0] - 0.6 * category.radius * scale * math.cos(pose.yaw), \
                    centre[1] + 0.6 * category.radius * scale * math.sin(pose.yaw)
                assert _share(_disk(image, behind, 0.25 * category.radius * scale), pictures.CHARACTER_COLOUR) \
                    > 0.7, (k, node_id)
        # a corner of the axes away from every instance is the floor
        far = [(left + 4, top + 4), (right - 4, top + 4), (left + 4, bottom - 4), (right - 4, bottom - 4)]
        floors = [_share(_disk(image, corner, 2.0), pictures.FLOOR, 6) for corner in far]
        assert max(floors) > 0.9, k


def test_the_legend_names_every_interaction_used_in_its_colour_and_the_title_the_label(drawn):
    spec, snippet, _, images = drawn
    colours = pictures.edge_colours(spec)
    used = {c for f in snippet.keyframes for _, _, c in f.interactions()}
    legend = images[0][pictures.LEGEND_TILE[1]:]
    for category in used:
        assert (np.abs(legend - _rgb(colours[category])).sum(axis=-1) < 30).sum() > 20, category
    for colour in (pictures.CHARACTER_COLOUR, pictures.OBJECT_COLOUR, pictures.BODY_COLOUR, pictures.HEAD_COLOUR):
        assert (np.abs(legend - _rgb(colour)).sum(axis=-1) < 30).sum() > 20, colour
    entries = pictures.legend_entries(snippet, colours)
    assert [e[2] for e in entries][:2] == ["character", "object"] and used <= {e[2] for e in entries}
    title = images[0][: pictures.TITLE_TILE[3]]
    assert (title.sum(axis=-1) < 300).sum() > 30  # dark text on white
    assert all(np.array_equal(image[pictures.LEGEND_TILE[1]:], legend) for image in images)  # painted once


def test_ticks_are_round_and_inside_the_limits():
    ticks, decimals = pictures._ticks(-1.24, 1.76, 9)
    assert ticks == [-1.0, -0.5, 0.0, 0.5, 1.0, 1.5] and decimals == 1
    ticks, decimals = pictures._ticks(0.13, 0.87, 4)
    assert ticks == [0.2, 0.4, 0.6, 0.8] and decimals == 1
    assert pictures._number(-0.5, 1) == "\u22120.5"


def test_no_matplotlib_draws_the_pictures(drawn):
    """The pictures' module paints with PIL: a fresh interpreter importing it and painting a description has no
    matplotlib in sys.modules (the GIF's background still has it: app.export.render)."""
    import subprocess
    import sys

    code = ("import sys; from dsl.spec import load_spec; from app.export import pictures; "
            "pictures.warm_up(load_spec('specs/restaurant.yaml')); print('matplotlib' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"


# -- the GIF, shared out ----------------------------------------------------------------------------------------


def test_a_gif_painted_in_two_parts_and_joined_is_the_gif_painted_whole():
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    snippet = read_snippet(WALK)
    animation = animate(snippet, spec, fps=frames.GIF_FPS)
    canvas = render.gif_canvas(snippet, spec, animation)
    painted = frames.paint_frames(canvas, snippet, spec, animation)
    whole = frames.gif_bytes(painted, frames.GIF_FPS)
    n = len(animation.times)
    splits = {frames.gif_split(animation, share) for share in (0.2, 0.45, 0.7)}
    assert len(splits) == 3 and None not in splits
    for split in splits:
        assert animation.keyframe_at(split) is None and animation.keyframe_at(split - 1) is None
        head = frames.gif_bytes(frames.paint_frames(canvas, snippet, spec, animation, range(split)), frames.GIF_FPS)
        tail = frames.gif_tail(frames.paint_frames(canvas, snippet, spec, animation, range(split - 1, n)),
                               frames.GIF_FPS)
        joined = frames.gif_join(head, tail)
        assert joined == whole, split
        # the join is a GIF that plays every frame: as many frames as the whole, with its durations
        gif = Image.open(__import__("io").BytesIO(joined))
        assert gif.n_frames == Image.open(__import__("io").BytesIO(whole)).n_frames
        assert len(head) < len(whole) and len(tail) < len(whole)
    # a tail cut wrongly (one frame short: its first frame is not the head's last) is not the GIF
    split = sorted(splits)[1]
    head = frames.gif_bytes(frames.paint_frames(canvas, snippet, spec, animation, range(split)), frames.GIF_FPS)
    wrong = frames.gif_tail(frames.paint_frames(canvas, snippet, spec, animation, range(split, n)), frames.GIF_FPS)
    assert frames.gif_join(head, wrong) != whole


def test_a_gif_tail_refuses_a_start_like_the_frame_before_it():
    image = Image.new("P", (8, 8), 0)
    with pytest.raises(ValueError, match="unlike the one before"):
        frames.gif_tail([image, image.copy()], frames.GIF_FPS)
    with pytest.raises(ValueError, match="trailer"):
        frames.gif_join(b"GIF89a", b"")


def test_no_split_where_the_animation_ends_in_a_held_keyframe():
    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    animation = animate(read_snippet(WALK), spec, fps=frames.GIF_FPS)
    n = len(animation.times)
    last = max(i for i in range(n) if animation.keyframe_at(i) is None)
    assert frames.gif_split(animation, (last + 1) / n) is None


# -- the bodies drawn are the bodies the check measures ----------------------------------------------------------

# make run-like poses in the restaurant (metres, radians; 90° faces +y, towards a table there), each pair with
# whether the independent check finds the two colliding, and at which band
BODIES = {
    "two sitters 0.45 m apart": ([("customer", 0.0, 0.0, math.pi / 2), ("customer", 0.45, 0.0, math.pi / 2)], None),
    "a waiter standing beside a sitter": ([("customer", 0.0, 0.0, math.pi / 2), ("waiter", 0.44, 0.05, math.pi / 2)],
                                          None),
    # the waiter's torso over the sitter's knees: one above the other, which the check lets be
    "a waiter over a sitter's knees": ([("customer", 0.0, 0.0, math.pi / 2), ("waiter", 0.26, 0.33, 0.0)], None),
    "two sitters 0.35 m apart": ([("customer", 0.0, 0.0, math.pi / 2), ("customer", 0.35, 0.0, math.pi / 2)], "torso"),
    "two sitters knee to knee": ([("customer", 0.0, 0.0, 0.0), ("customer", 0.5, 0.0, math.pi)], "legs"),
}


def _body_shapes(spec, category: str, x: float, y: float, yaw: float) -> dict[str, list]:
    """What the top-down view paints of a character's body: its marks by band (the torso's solid, the legs' light)."""
    marks = frames.scene_marks({"a": spec.categories[category]}, {"a": np.array([x, y, 0.0, yaw, 0.0])}, {})
    return {"torso": [m for m in marks if m.fill == frames.CHARACTER_COLOUR],
            "legs": [m for m in marks if m.fill == frames.LEGS_FILL]}


def _painted(mark, scale: float = 200.0) -> np.ndarray:
    """The pixels one mark paints (True), alone on a white canvas 4 m across at ``scale`` pixels a metre."""
    size = int(4 * scale)
    image = Image.new("RGB", (size, size), "white")
    painter = frames.PilPainter(np.array([size / 2, size / 2]), np.array([scale, 0.0]), np.array([0.0, -scale]),
                                pictures.DPI, pictures.font_file())
    painter.paint(image, [mark])
    return np.asarray(image).astype(int).sum(axis=-1) < 3 * 255 - 30


@pytest.mark.parametrize("name", sorted(BODIES))
def test_characters_are_drawn_as_the_bodies_the_check_measures_overlapping_only_where_it_fails(name):
    """The top-down view draws a character's bands (its torso, its legs) as the independent check poses and measures
    them, not its 0.25 m bounding disc: two of one band overlap in the drawing (their geometry and their painted
    pixels) where, and only where, the check finds those bands colliding."""
    from app.check import check_snippet, penetration_depth, pose_footprint
    from snippet.model import CharacterPose, KeyframeDescription, Snippet

    spec = load_spec(ROOT / "specs" / "restaurant.yaml")
    bodies, colliding = BODIES[name]
    frame = KeyframeDescription.build([(f"c{m}", category) for m, (category, *_) in enumerate(bodies)], [])
    poses = {f"c{m}": CharacterPose((x, y, 0.0), yaw) for m, (_, x, y, yaw) in enumerate(bodies)}
    verdict = check_snippet(Snippet("bodies", "restaurant", (frame,), (poses,)), spec, walks=False)
    collisions = [f for f in verdict.failures if f.kind == "collision"]
    assert bool(collisions) == (colliding is not None), format(collisions)
    drawn = [_body_shapes(spec, category, x, y, yaw) for category, x, y, yaw in bodies]
    for band in ("torso", "legs"):
        # the check's depth between the two characters' bands of that name (the same heights: both on the floor)
        posed = [[pose_footprint(b.footprint, x, y, yaw, b.low, b.high, b.name)
                  for b in spec.categories[category].bands if b.name == band] for category, x, y, yaw in bodies]
        depth = max(penetration_depth(p, q) for p in posed[0] for q in posed[1])
        assert (depth > 0.01) == (colliding == band), (band, depth)
        (a,), (b,) = drawn[0][band], drawn[1][band]
        assert a.kind == b.kind == "circle"
        # the geometry painted is the check's: the same centres and radii
        for marks, shapes in zip((a, b), posed, strict=True):
            assert marks.radius == pytest.approx(shapes[0].radius)
            assert marks.points[0] == pytest.approx(shapes[0].centre)
        overlap = a.radius + b.radius - math.dist(a.points[0], b.points[0])
        assert overlap == pytest.approx(depth if depth > 0 else overlap, abs=1e-9)
        assert (overlap > 0) == (colliding == band), (band, overlap)
        shared = int((_painted(a) & _painted(b)).sum())  # the pixels both paint
        assert (shared > 0) == (colliding == band), (band, shared)
    # a torso is never drawn under another's legs: the legs lie beneath every torso, whatever their order
    assert max(m.zorder for d in drawn for m in d["legs"]) < min(m.zorder for d in drawn for m in d["torso"])
    # its facing shows: the nose points where it faces, inside its torso
    for (category, x, y, yaw), shapes in zip(bodies, drawn, strict=True):
        marks = frames.scene_marks({"a": spec.categories[category]}, {"a": np.array([x, y, 0.0, yaw, 0.0])}, {})
        (nose,) = [m for m in marks if m.fill == frames.BODY_COLOUR]
        tip = np.array(nose.points[0]) - (x, y)
        assert np.dot(tip, (math.cos(yaw), math.sin(yaw))) == pytest.approx(np.hypot(*tip))
        assert np.hypot(*tip) < shapes["torso"][0].radius
