"""The keyframe pictures (the paper's Fig. 3 and Fig. 8) painted with PIL alone, no matplotlib.

Each picture is 1100 × 550 pixels: the snippet's label on top, the keyframe description's graph on the left
(characters blue, objects red, real instances squares and virtual ones circles, one arrow per interaction, in its
category's colour, statuses in yellow boxes), the instantiated scene top-down on the right (the marks of
:func:`app.export.frames.scene_marks`, painted by :class:`app.export.frames.PilPainter`, in axes of metres with
ticks), and the legend underneath. The picture is made of four tiles that never overlap (the title's band, the
graph, the scene, the legend's band), each painted at twice the size and halved (a box filter: antialiased
edges, the same pixels on any machine), so that

- the graph's tile (:meth:`KeyframePicture.draw_description`) needs only the keyframe descriptions: ``snippet
  run``'s drawing process paints it while the solver places the instances;
- the title's and the legend's bands are the same for every picture of a snippet: painted once
  (:class:`KeyframePictures`);
- the scene's tile is painted once the poses are known.

Matplotlib drew these before (about 0.35 s a picture; this, about a hundredth of it): the layout follows what it drew
(an 11 × 5.5 in figure at 100 dpi, the graph's axes 1 : 1.25 the scene's, the same fonts, sizes and colours).
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Mapping, Sequence
from functools import cache
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from app.animation import Animation
from app.export.frames import (
    ATTACH_COLOUR,
    BODY_COLOUR,
    CHARACTER_COLOUR,
    FURNITURE_FILL,
    HEAD_COLOUR,
    LEGS_FILL,
    OBJECT_COLOUR,
    PilPainter,
    _categories,
    scene_marks,
)
from dsl.spec import Category, Spec
from snippet.model import Snippet
from snippet.state import pose_row

DPI = 100
SIZE = (1100, 550)  # pixels: matplotlib's 11 x 5.5 in figure at 100 dpi
SUPER = 2  # every tile is painted this many times larger and reduced: antialiased edges and text
# the figure's parts, in pixels from the top left (matplotlib's subplots_adjust(left=0.02, right=0.98, top=0.91,
# bottom=0.14, wspace=0.08) of two axes 1 : 1.25 wide)
_AXES_TOP, _AXES_BOTTOM = 0.09 * SIZE[1], 0.86 * SIZE[1]
_WIDTHS = 0.96 * SIZE[0] / (2.25 + 0.08 * 1.125)  # one unit of the width ratios
GRAPH_BOX = (0.02 * SIZE[0], _AXES_TOP, 0.02 * SIZE[0] + _WIDTHS, _AXES_BOTTOM)
SCENE_BOX = (0.98 * SIZE[0] - 1.25 * _WIDTHS, _AXES_TOP, 0.98 * SIZE[0], _AXES_BOTTOM)
# the tiles: (left, top, right, bottom) in whole pixels, side by side with no overlap
TITLE_TILE = (0, 0, SIZE[0], 26)
GRAPH_TILE = (0, 26, 494, 508)
SCENE_TILE = (494, 26, SIZE[0], 508)
LEGEND_TILE = (0, 508, SIZE[0], SIZE[1])
STATUS_FILL, STATUS_EDGE, STATUS_TEXT = "#fff6bf", "#c9b458", "#111144"
FLOOR, WALL = "#fbfbf8", "#666666"
# matplotlib's tab10, Dark2 and Set1 colour maps, one after the other: an interaction category's colour
EDGE_PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
                "#17becf", "#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666",
                "#e41a1c", "#377eb8", "#4daf4a", "#984ea3", "#ff7f00", "#ffff33", "#a65628", "#f781bf", "#999999")


def points(size: float) -> float:
    """``size`` points in pixels of a painted tile (at :data:`SUPER` times the picture's size)."""
    return size * DPI / 72.0 * SUPER


@cache
def font_file(style: str = "") -> str:
    """DejaVu Sans (``style`` ``"Oblique"``: its italic), the font matplotlib ships and drew the pictures with,
    found without importing matplotlib."""
    spec = importlib.util.find_spec("matplotlib")
    folder = Path(spec.origin).parent / "mpl-data" / "fonts" / "ttf"
    return str(folder / (f"DejaVuSans-{style}.ttf" if style else "DejaVuSans.ttf"))


@cache
def font(size: float, style: str = "") -> ImageFont.FreeTypeFont:
    """DejaVu Sans at ``size`` points, for a painted tile."""
    return ImageFont.truetype(font_file(style), max(1, int(round(points(size)))))


def edge_colours(spec: Spec) -> dict[str, str]:
    """A fixed colour per interaction category of the spec, in the spec's order (the same in every
    picture of a venue).

    >>> from dsl.spec import load_spec
    >>> colours = edge_colours(load_spec("specs/restaurant.yaml"))
    >>> colours["look at"] != colours["hold"], "walking" in colours
    (True, False)
    """
    names = [name for name, edge in spec.edges.items() if not edge.is_self]
    return {name: EDGE_PALETTE[i % len(EDGE_PALETTE)] for i, name in enumerate(names)}


def graph_layout(snippet: Snippet) -> dict[str, np.ndarray]:
    """Node positions for the graph panels: one layout of the union of all keyframes, so an instance
    stays in its place from keyframe to keyframe (Kamada-Kawai: deterministic)."""
    import networkx as nx

    union = nx.Graph()
    for node_id in snippet.instance_ids:
        union.add_node(node_id)
    for frame in snippet.keyframes:
        for u, v, _ in frame.interactions():
            union.add_edge(u, v)
    if len(union) == 1:
        return {next(iter(union)): np.zeros(2)}
    start = nx.circular_layout(sorted(union))
    layout = nx.kamada_kawai_layout(union, pos=start)
    names = sorted(layout)
    spread = _spread(np.array([layout[n] for n in names], dtype=float))
    return {n: spread[m] for m, n in enumerate(names)}


def _spread(positions: np.ndarray, spacing: float = 0.5, rounds: int = 300) -> np.ndarray:
    """Push nodes apart until no two are closer than ``spacing`` (in a layout scaled to [-1, 1]), so their
    labels do not pile up; Kamada-Kawai puts the neighbours of a busy node close together.

    >>> out = _spread(np.array([[0.0, 0.0], [0.01, 0.0], [1.0, 1.0]]))
    >>> bool(np.hypot(*(out[0] - out[1])) >= 0.5 - 1e-6)
    True
    """
    if len(positions) == 0:  # a snippet with no instances at all: nothing to spread
        return positions.reshape(0, 2)
    positions = positions - positions.mean(axis=0)
    extent = float(np.abs(positions).max()) or 1.0
    positions = positions / extent
    n = len(positions)
    # coincident nodes part along a fixed direction of their own, so the result does not depend on luck
    nudge = np.stack([np.cos(np.arange(n) * 2.4), np.sin(np.arange(n) * 2.4)], axis=1) * 1e-3
    for _ in range(rounds):
        delta = positions[:, None, :] - positions[None, :, :]
        distance = np.hypot(delta[..., 0], delta[..., 1])
        np.fill_diagonal(distance, np.inf)
        short = distance < spacing
        if not short.any():
            break
        safe = np.where(distance > 1e-9, distance, 1.0)
        direction = np.where((distance > 1e-9)[..., None], delta / safe[..., None], nudge[:, None, :] * 1e3)
        push = np.where(short, (spacing - np.minimum(distance, spacing)) / 2, 0.0)
        positions = positions + (direction * push[..., None]).sum(axis=1) * 0.5
    return positions


def scene_bounds(spec: Spec, categories: Mapping[str, Category], positions: np.ndarray, ids: list[str],
                 margin: float = 0.5, smallest: float = 3.0) -> tuple[float, float, float, float]:
    """The part of the room to show: every instance's footprint at ``positions`` (rows of x, y for
    ``ids``) with a margin, at least ``smallest`` metres across, within the room's walls.

    >>> from dsl.spec import load_spec
    >>> spec = load_spec("specs/restaurant.yaml")
    >>> bounds = scene_bounds(spec, spec.categories, np.array([[0.0, 0.0], [1.0, 0.5]]), ["table", "waiter"])
    >>> [round(b, 2) for b in bounds]  # the table's bounding circle (0.72 m) and the waiter's, 3 m across
    [-1.24, 1.76, -1.49, 1.51]
    """
    x0, y0, x1, y1 = spec.room.bounds  # (an outline's bounding box)
    x0, y0, x1, y1 = x0 - 0.1, y0 - 0.1, x1 + 0.1, y1 + 0.1
    if not ids:  # an empty keyframe (a generator may sample one): the whole room
        return x0, x1, y0, y1
    radius = np.array([categories[i].radius for i in ids])
    lo = np.min(positions - radius[:, None], axis=0) - margin
    hi = np.max(positions + radius[:, None], axis=0) + margin
    for axis in range(2):
        if hi[axis] - lo[axis] < smallest:
            middle = (hi[axis] + lo[axis]) / 2
            lo[axis], hi[axis] = middle - smallest / 2, middle + smallest / 2
    lo = np.maximum(lo, (x0, y0))
    hi = np.minimum(hi, (x1, y1))
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


# -- painting a tile -------------------------------------------------------------------------------------------


class Tile:
    """A part of the picture (``box``: left, top, right, bottom in the picture's pixels) painted at :data:`SUPER`
    times its size; :meth:`image` halves it. Coordinates given to its methods are the picture's pixels."""

    def __init__(self, box: tuple[int, int, int, int]):
        self.box = box
        self.canvas = Image.new("RGB", ((box[2] - box[0]) * SUPER, (box[3] - box[1]) * SUPER), "white")
        self.draw = ImageDraw.Draw(self.canvas)

    def at(self, x: float, y: float) -> tuple[float, float]:
        """The painted canvas's pixel of the picture's pixel (x, y)."""
        return (x - self.box[0]) * SUPER, (y - self.box[1]) * SUPER

    def text(self, x: float, y: float, text: str, size: float, fill: str, anchor: str = "mm",
             style: str = "") -> tuple[float, float, float, float]:
        """One line of text at the picture's pixel (x, y), ``anchor`` as PIL's; its box, in canvas pixels."""
        where = self.at(x, y)
        face = font(size, style)
        self.draw.text(where, text, fill=fill, font=face, anchor=anchor)
        return self.draw.textbbox(where, text, font=face, anchor=anchor)

    def lines(self, x: float, top: float, lines: Sequence[str], size: float, fill: str) -> None:
        """Lines of text centred on x, the first one's top at ``top`` (matplotlib's line spacing, 1.2)."""
        step = 1.2 * points(size) / SUPER
        for m, line in enumerate(lines):
            self.text(x, top + m * step, line, size, fill, anchor="ma")

    def image(self) -> Image.Image:
        return self.canvas.reduce(SUPER)


def _ticks(lo: float, hi: float, most: int) -> tuple[list[float], int]:
    """Round ticks within [lo, hi], at most ``most`` + 1 of them, steps of 1, 2, 2.5 or 5 times a power of ten (as
    matplotlib's tick locator chooses), and the decimals their labels need.

    >>> _ticks(-1.5, 1.5, 9)
    ([-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5], 1)
    >>> _ticks(0.0, 10.0, 3)
    ([0.0, 5.0, 10.0], 0)
    """
    span = max(hi - lo, 1e-9)
    power = 10.0 ** math.floor(math.log10(span / max(most, 1)))
    for mantissa in (1, 2, 2.5, 5, 10, 20):
        step = mantissa * power
        if span / step <= most:
            break
    first = math.ceil(lo / step - 1e-9)
    ticks = [round(k * step, 10) for k in range(first, int(math.floor(hi / step + 1e-9)) + 1)]
    decimals = max(0, -int(math.floor(math.log10(step) + 1e-9)) + (1 if mantissa == 2.5 else 0))
    return [t + 0.0 for t in ticks], decimals


def _number(value: float, decimals: int) -> str:
    return f"{value:.{decimals}f}".replace("-", "\u2212")  # matplotlib's minus sign


# -- the graph's tile ------------------------------------------------------------------------------------------


def _arc(start: np.ndarray, end: np.ndarray, rad: float, shrink: float, samples: int = 48) -> np.ndarray:
    """matplotlib's ``arc3`` connection from ``start`` to ``end`` (pixels, rows down): the quadratic Bézier curve
    whose control point is ``rad`` times the chord off its middle, its ends cut where it leaves the disks of
    ``shrink`` pixels around them."""
    delta = end - start
    control = (start + end) / 2 + rad * np.array([-delta[1], delta[0]])
    t = np.linspace(0.0, 1.0, samples)[:, None]
    curve = (1 - t) ** 2 * start + 2 * (1 - t) * t * control + t ** 2 * end
    keep = (np.hypot(*(curve - start).T) >= shrink) & (np.hypot(*(curve - end).T) >= shrink)
    return curve[keep]


def draw_graph(tile: Tile, frame, layout: Mapping[str, np.ndarray], spec: Spec, colours: Mapping[str, str],
               title: str) -> None:
    """One keyframe description in the graph's axes: nodes at ``layout``, one arrow per interaction category
    (several between one pair: side by side arcs), names under the nodes and statuses over them."""
    left, top, right, bottom = GRAPH_BOX
    spots = np.array(list(layout.values())) if layout else np.zeros((1, 2))
    lo, hi = spots.min(0), spots.max(0)
    pad = 0.3 + 0.1 * float(np.max(hi - lo))
    (x0, y0), (x1, y1) = lo - pad, hi + pad

    def pixel(x: float, y: float) -> np.ndarray:
        return np.array([left + (x - x0) / (x1 - x0) * (right - left), bottom - (y - y0) / (y1 - y0) * (bottom - top)])

    tile.text((left + right) / 2, top - points(6) / SUPER, title, 9, "black", anchor="ms")
    draw, at = tile.draw, tile.at
    categories = {name: spec.categories[name] for name in {n.category for n in frame.nodes}}
    pairs: dict[tuple[str, str], list[str]] = {}
    for u, v, category in frame.interactions():
        pairs.setdefault((u, v), []).append(category)
    width = int(round(points(1.5)))
    head_length, head_half = points(0.4 * 11), points(0.2 * 11)
    for (u, v), names in pairs.items():
        start, end = (np.array(at(*pixel(*layout[n]))) for n in (u, v))
        for m, name in enumerate(names):
            curve = _arc(start, end, 0.12 + 0.14 * m, points(11))
            if len(curve) < 2:  # the nodes touch: no room for an arrow
                continue
            colour = colours.get(name, "black")
            tip, back = curve[-1], curve[-2]
            direction = (tip - back) / max(float(np.hypot(*(tip - back))), 1e-9)
            base = tip - head_length * direction
            side = np.array([-direction[1], direction[0]]) * head_half
            shaft = [tuple(p) for p in curve[np.hypot(*(curve - tip).T) >= head_length * 0.5]] + [tuple(base)]
            draw.line(shaft, fill=colour, width=width, joint="curve")
            draw.polygon([tuple(tip), tuple(base + side), tuple(base - side)], fill=colour)
    radius = points(math.sqrt(260)) / 2  # matplotlib's scatter of s=260: a marker 16.1 points across
    for node in frame.nodes:
        cx, cy = at(*pixel(*layout[node.id]))
        colour = CHARACTER_COLOUR if categories[node.category].is_character else OBJECT_COLOUR
        box = (cx - radius, cy - radius, cx + radius, cy + radius)
        edge = int(round(points(1.5)))
        if node.fixed:  # real instances are squares, virtual ones circles (Fig. 13)
            draw.rectangle(box, fill=colour, outline="white", width=edge)
        else:
            draw.ellipse(box, fill=colour, outline="white", width=edge)
    for node in frame.nodes:
        x, y = layout[node.id]
        px, py = pixel(x, y - 0.09)
        tile.lines(px, py, [node.id] if node.id == node.category else [node.id, f"({node.category})"], 7, "black")
        statuses = sorted(frame.statuses(node.id))
        if statuses:
            sx, sy = at(*pixel(x, y + 0.08))
            text, face = ", ".join(statuses), font(7, "Oblique")
            l0, t0, r0, b0 = draw.textbbox((sx, sy), text, font=face, anchor="md")
            pad = points(0.15 * 7)
            draw.rounded_rectangle((l0 - pad, t0 - pad, r0 + pad, b0 + pad), radius=pad, fill=STATUS_FILL,
                                   outline=STATUS_EDGE, width=max(1, int(round(points(0.6)))))
            draw.text((sx, sy), text, fill=STATUS_TEXT, font=face, anchor="md")


# -- the scene's tile ------------------------------------------------------------------------------------------


def scene_axes(bounds: tuple[float, float, float, float]) -> tuple[tuple[float, float, float, float], float]:
    """The scene's axes in the picture's pixels for ``bounds`` (x0, x1, y0, y1 in metres), the scene's box shrunk
    to the bounds' shape about its centre (matplotlib's equal aspect), and its pixels per metre."""
    left, top, right, bottom = SCENE_BOX
    scale = min((right - left) / (bounds[1] - bounds[0]), (bottom - top) / (bounds[3] - bounds[2]))
    width, height = scale * (bounds[1] - bounds[0]), scale * (bounds[3] - bounds[2])
    cx, cy = (left + right) / 2, (top + bottom) / 2
    return (cx - width / 2, cy - height / 2, cx + width / 2, cy + height / 2), scale


def draw_scene_axes(tile: Tile, spec: Spec, bounds: tuple[float, float, float, float], marks: list, title: str,
                    font_path: str) -> None:
    """The room (floor, walls), the marks, the frame with its ticks and labels, and the title."""
    box, scale = scene_axes(bounds)
    left, top, right, bottom = box
    x0, x1, y0, y1 = bounds
    # world metres -> canvas pixels
    ox, oy = tile.at(left - x0 * scale, bottom + y0 * scale)
    painter = PilPainter(np.array([ox, oy]), np.array([scale * SUPER, 0.0]), np.array([0.0, -scale * SUPER]),
                         DPI * SUPER, font_path)
    # everything of the axes is painted on a canvas of its own, so that nothing spills out of its frame
    inside = Tile((int(math.floor(left)), int(math.floor(top)), int(math.ceil(right)), int(math.ceil(bottom))))
    shift = np.array(tile.at(*inside.box[:2]))
    painter.origin = painter.origin - shift
    room = inside.draw
    if spec.room.shaped:
        floor = [painter.px(p) for p in spec.room.outline()]
    else:
        hx, hy = spec.room_size[0] / 2, spec.room_size[1] / 2
        floor = [painter.px(p) for p in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))]
    room.polygon(floor, fill=FLOOR)
    wall = int(round(points(2.5)))
    for a, b in spec.room.walls().segments:  # the walls; a door is a gap between two of them
        pa, pb = np.array(painter.px(a)), np.array(painter.px(b))
        along = (pb - pa) / max(float(np.hypot(*(pb - pa))), 1e-9) * wall / 2  # projecting caps
        room.line([tuple(pa - along), tuple(pb + along)], fill=WALL, width=wall)
    painter.paint(inside.canvas, marks)
    tile.canvas.paste(inside.canvas, tuple(int(v) for v in shift))
    # the frame, the ticks and their labels
    draw = tile.draw
    line = max(1, int(round(points(0.8))))
    # the frame on whole pixels of the picture: one crisp dark pixel wide, not two grey ones
    a, b = tile.at(round(left) - 1, round(top) - 1), tile.at(round(right) + 1, round(bottom) + 1)
    draw.rectangle((a[0], a[1], b[0] - 1, b[1] - 1), outline="black", width=SUPER)
    tick = points(3.5) / SUPER
    for value in _ticks(x0, x1, max(1, min(9, int((right - left) * 72 / DPI // 18))))[0]:
        x = left + (value - x0) * scale
        draw.line([tile.at(x, bottom), tile.at(x, bottom + tick)], fill="black", width=line)
    ticks, decimals = _ticks(x0, x1, max(1, min(9, int((right - left) * 72 / DPI // 18))))
    for value in ticks:
        tile.text(left + (value - x0) * scale, bottom + 2 * tick, _number(value, decimals), 6, "black", anchor="ma")
    ticks, decimals = _ticks(y0, y1, max(1, min(9, int((bottom - top) * 72 / DPI // 12))))
    widest = 0.0
    for value in ticks:
        y = bottom - (value - y0) * scale
        draw.line([tile.at(left - tick, y), tile.at(left, y)], fill="black", width=line)
        label = tile.text(left - 2 * tick, y, _number(value, decimals), 6, "black", anchor="rm")
        widest = max(widest, (label[2] - label[0]) / SUPER)
    tile.text((left + right) / 2, bottom + 2 * tick + points(6) / SUPER * 1.25, "x (m)", 7, "black", anchor="ma")
    # the y label, turned a quarter
    face = font(7)
    l0, t0, r0, b0 = face.getbbox("y (m)")
    label = Image.new("L", (r0 + 2, b0 + 2), 0)
    ImageDraw.Draw(label).text((1, 1), "y (m)", fill=255, font=face)
    label = label.rotate(90, expand=True)
    cx, cy = tile.at(left - 2 * tick - widest - points(4) / SUPER, (top + bottom) / 2)
    tile.canvas.paste(Image.new("RGB", label.size, "black"), (int(cx - label.width), int(cy - label.height / 2)),
                      label)
    tile.text((left + right) / 2, top - points(6) / SUPER, title, 9, "black", anchor="ms")


# -- the title's and the legend's bands ------------------------------------------------------------------------


def draw_title(tile: Tile, label: str) -> None:
    tile.text(SIZE[0] / 2, 0.02 * SIZE[1], f"{label!r}", 10, "black", anchor="ma")


def legend_entries(snippet: Snippet, colours: Mapping[str, str]) -> list[tuple[str, str, str]]:
    """The legend's entries, ``(kind of handle, colour, label)``: the two node kinds, real and virtual where a
    scene file's instances are, every interaction category the snippet uses, and the top-down view's marks."""
    used = sorted({c for frame in snippet.keyframes for _, _, c in frame.interactions()},
                  key=lambda c: list(colours).index(c) if c in colours else len(colours))
    entries = [("dot", CHARACTER_COLOUR, "character"), ("dot", OBJECT_COLOUR, "object")]
    if any(node.fixed for frame in snippet.keyframes for node in frame.nodes):
        entries += [("square", "#777777", "real"), ("dot", "#777777", "virtual")]
    entries += [("line", colours.get(c, "black"), c) for c in used]
    entries += [("legs", LEGS_FILL, "legs (below the torso)"), ("triangle", BODY_COLOUR, "body direction"),
                ("line", HEAD_COLOUR, "head direction"),
                ("held", ATTACH_COLOUR, "held (at the hand)"), ("seat", CHARACTER_COLOUR, "occupied seat")]
    return entries


def draw_legend(tile: Tile, entries: list[tuple[str, str, str]]) -> None:
    """The legend centred at the picture's foot, at most 7 columns, filled column by column (matplotlib's)."""
    columns = min(len(entries), 7)
    rows = math.ceil(len(entries) / columns)
    face = font(7)
    size = points(7) / SUPER  # the font's size in picture pixels
    handle, gap, spacing = 2.0 * size, 0.8 * size, 2.0 * size
    step = 1.5 * size  # a row and the space between rows
    widths = []
    for c in range(math.ceil(len(entries) / rows)):
        texts = [entries[m][2] for m in range(c * rows, min(len(entries), (c + 1) * rows))]
        widths.append(handle + gap + max(face.getlength(t) for t in texts) / SUPER)
    total = sum(widths) + spacing * (len(widths) - 1)
    bottom = SIZE[1] - 0.9 * size
    x = (SIZE[0] - total) / 2
    draw = tile.draw
    for c, width in enumerate(widths):
        for r in range(rows):
            m = c * rows + r
            if m >= len(entries):
                break
            kind, colour, text = entries[m]
            y = bottom - (rows - r - 0.5) * step
            cx, cy = tile.at(x + handle / 2, y)
            half = points(8) / 2  # an 8-point marker
            if kind == "dot":
                draw.ellipse((cx - half, cy - half, cx + half, cy + half), fill=colour)
            elif kind == "legs":  # a character's lower bands: light, outlined in the characters' blue
                draw.ellipse((cx - half, cy - half, cx + half, cy + half), fill=colour, outline=CHARACTER_COLOUR,
                             width=int(round(points(0.8))))
            elif kind == "square":
                draw.rectangle((cx - half, cy - half, cx + half, cy + half), fill=colour)
            elif kind == "triangle":  # matplotlib's ">" marker
                draw.polygon([(cx + half, cy), (cx - half, cy - half), (cx - half, cy + half)], fill=colour)
            elif kind == "seat":
                ends = tile.at(x, y - 0.35 * size), tile.at(x + handle, y + 0.35 * size)
                draw.rectangle((ends[0][0], ends[0][1], ends[1][0], ends[1][1]), fill=FURNITURE_FILL, outline=colour,
                               width=int(round(points(2))))
            else:  # a line, and the held's with a dot on it
                a, b = tile.at(x, y), tile.at(x + handle, y)
                draw.line([a, b], fill=colour, width=int(round(points(2 if kind == "line" else 1.2))))
                if kind == "held":
                    dot = points(3) / 2
                    draw.ellipse((cx - dot, cy - dot, cx + dot, cy + dot), fill=colour)
            tile.text(x + handle + gap, y, text, 7, "black", anchor="lm")
        x += width + spacing


# -- the pictures ----------------------------------------------------------------------------------------------


class KeyframePicture:
    """The graph of keyframe k beside its instantiated scene, with the title above and the legend underneath,
    painted in two steps: :meth:`draw_description` paints the graph's tile, which needs only the keyframe
    descriptions (``snippet`` may have no poses yet); :meth:`draw_scene` paints the scene's and puts the picture
    together. The tiles never overlap, so the two steps give the pixels of one."""

    def __init__(self, snippet: Snippet, spec: Spec, k: int, layout, colours):
        self.snippet, self.spec, self.k = snippet, spec, k
        self.layout, self.colours = layout, colours
        self.description: Image.Image | None = None

    def draw_description(self) -> None:
        tile = Tile(GRAPH_TILE)
        draw_graph(tile, self.snippet.keyframes[self.k], self.layout, self.spec, self.colours,
                   f"keyframe {self.k + 1} of {len(self.snippet.keyframes)}: description")
        self.description = tile.image()

    def draw_scene(self, snippet: Snippet, spec: Spec, animation: Animation,
                   bounds: tuple[float, float, float, float], bands: tuple[Image.Image, Image.Image]) -> Image.Image:
        """The whole picture: the instantiated scene of keyframe k (``bounds``: the part of the room shown) beside
        the description, with ``bands``: the title's and the legend's (:meth:`KeyframePictures.bands`)."""
        if self.description is None:
            self.draw_description()
        k = self.k
        categories = _categories(snippet, spec)
        frame = snippet.keyframes[k]
        i = int(animation.keyframe_frames[k])
        attachments = {node_id: (t.parent[i], t.anchors[i]) for node_id, t in animation.tracks.items()
                       if t.visible[i] and t.parent[i] is not None}
        rows = {node_id: pose_row(pose) for node_id, pose in snippet.poses[k].items()}
        reclines = {node_id: float(t.recline[i]) for node_id, t in animation.tracks.items()
                    if getattr(t, "recline", None) is not None and t.visible[i]}
        marks = scene_marks(categories, rows, attachments,
                            {n.id: ", ".join(sorted(frame.statuses(n.id))) for n in frame.nodes},
                            real=snippet.fixed_ids, reclines=reclines)
        tile = Tile(SCENE_TILE)
        draw_scene_axes(tile, spec, bounds, marks, f"instantiated ({snippet.venue})", font_file())
        picture = Image.new("RGB", SIZE, "white")
        for part, box in ((bands[0], TITLE_TILE), (self.description, GRAPH_TILE), (tile.image(), SCENE_TILE),
                          (bands[1], LEGEND_TILE)):
            picture.paste(part, box[:2])
        return picture


class KeyframePictures:
    """Every keyframe picture of a snippet (:class:`KeyframePicture`), the descriptions' tiles paintable from its
    keyframe descriptions alone, before its poses exist; the title's and the legend's bands painted once."""

    def __init__(self, snippet: Snippet, spec: Spec):
        self.snippet, self.spec = snippet, spec
        self.layout = graph_layout(snippet)
        self.colours = edge_colours(spec)
        self.pictures: dict[int, KeyframePicture] = {}
        self._bands: tuple[Image.Image, Image.Image] | None = None

    def bands(self) -> tuple[Image.Image, Image.Image]:
        """The title's band and the legend's, the same in every picture of the snippet."""
        if self._bands is None:
            title, legend = Tile(TITLE_TILE), Tile(LEGEND_TILE)
            draw_title(title, self.snippet.label)
            draw_legend(legend, legend_entries(self.snippet, self.colours))
            self._bands = (title.image(), legend.image())
        return self._bands

    def picture(self, k: int) -> KeyframePicture:
        if k not in self.pictures:
            self.pictures[k] = KeyframePicture(self.snippet, self.spec, k, self.layout, self.colours)
        return self.pictures[k]

    def draw_descriptions(self, keyframes: Sequence[int] | None = None) -> None:
        for k in range(len(self.snippet.keyframes)) if keyframes is None else keyframes:
            self.picture(k).draw_description()
        self.bands()

    def images(self, posed: Snippet, animation: Animation, keyframes: Sequence[int] | None = None,
               done=None) -> list[Image.Image]:
        """The pictures of ``keyframes`` (default: all) of ``posed``, the snippet with poses whose keyframe
        descriptions these are; ``done(k, image)`` is told of each as it is drawn."""
        if posed.keyframes != self.snippet.keyframes or posed.label != self.snippet.label:
            raise ValueError("the posed snippet's keyframe descriptions are not those drawn")
        categories = _categories(posed, self.spec)
        out = []
        for k in range(len(posed.poses)) if keyframes is None else keyframes:
            frame = posed.poses[k]
            # each keyframe's own view: one for all would shrink a scene to the far end of the longest walk
            bounds = scene_bounds(self.spec, categories, np.array([p.position[:2] for p in frame.values()]),
                                  list(frame))
            image = self.picture(k).draw_scene(posed, self.spec, animation, bounds, self.bands())
            self.pictures.pop(k)  # a picture is put together once: its description's memory goes back
            out.append(image)
            if done is not None:
                done(k, image)
        return out


def keyframe_images(snippet: Snippet, spec: Spec, animation: Animation,
                    keyframes: Sequence[int] | None = None) -> list[Image.Image]:
    """Each keyframe's picture (``keyframes``: only those, by index; each picture is the same whichever are
    drawn, so two processes can share them out)."""
    return KeyframePictures(snippet, spec).images(snippet, animation, keyframes)


def warm_up(spec: Spec) -> None:
    """Paint one throwaway keyframe description (two instances of the venue's first categories, joined by its
    first interaction): what the first picture loads (networkx and the layout's optimiser, the fonts) is loaded
    then, by a drawing process that waits for the keyframes (``snippet run``'s), not once they are there. Nothing
    is kept but those caches, which change no pixel of a later picture."""
    from snippet.model import KeyframeDescription

    nodes = [(f"warm-up-{i}", category) for i, category in enumerate(sorted(spec.categories)[:2])]
    edges = [e for e in spec.edges if not spec.edges[e].is_self][:1]
    frame = KeyframeDescription.build(nodes, [(nodes[0][0], nodes[1][0], edges[0])] if len(nodes) == 2 and edges
                                      else [])
    pictures = KeyframePictures(Snippet("warm-up", spec.venue, (frame,), source="warm-up"), spec)
    pictures.draw_descriptions()
    for size in (6, 6.5, 7, 8, 9, 10):  # the scene's and the GIF's text sizes
        font(size)
    font(7, "Oblique")
