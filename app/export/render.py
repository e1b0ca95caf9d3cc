"""Pictures of an instantiated snippet: keyframe figures like the paper's Fig. 3 and Fig. 8, and a GIF.

Per keyframe, the keyframe description graph (characters blue, objects red, interaction edges
coloured by category, statuses written on their nodes, a legend) beside a top-down view of the
instantiated scene (real instances of a scene file, ``fixed`` nodes, are squares in the graph and virtual
ones circles, as in the paper's Fig. 13): footprints from the spec's geometry, each character's body
direction (arrow) and head direction (orange line from the head), held items at the hand and tied to their
holder by a line, seated characters on a seat outlined in the sitter's colour, a character lying in bed along it
(its lying body, the head at the head end; the bed outlined as a seat is). ``snippet.gif`` plays the animation of
:mod:`app.animation` top-down, pausing at each keyframe, with every instance's animation label.

``snippet render SNIPPET.json -o OUT/`` writes ``OUT/keyframes.png`` (every keyframe, in a grid),
``OUT/keyframe-NN.png`` (one per keyframe) and ``OUT/snippet.gif``. The output folder appears
complete or not at all. Same input, same bytes: PNGs and the GIF carry no timestamps or versions.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: never a window

import matplotlib.pyplot as plt  # noqa: E402
import networkx as nx  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import font_manager, patches  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from PIL import Image, ImageColor  # noqa: E402

from app.animation import Animation, animate  # noqa: E402
from app.export.frames import (  # noqa: E402, F401 - the marks, the PIL painter and the GIF's frames, named here too
    ATTACH_COLOUR,
    BODY_COLOUR,
    CHARACTER_COLOUR,
    FURNITURE_EDGE,
    FURNITURE_FILL,
    FURNITURE_TEXT,
    GIF_FPS,
    HEAD_COLOUR,
    ITEM_FILL,
    KEYFRAME_TITLE,
    MARK_COLOURS,
    OBJECT_COLOUR,
    TITLE,
    GifCanvas,
    Mark,
    PilPainter,
    _categories,
    frame_state,
    gif_bytes,
    grid_image,
    paint_frames,
    picture_files,
    png_bytes,
    scene_marks,
    static_furniture,
)
from dsl.spec import Category, Spec  # noqa: E402
from snippet import guard  # noqa: E402
from snippet.errors import UserError  # noqa: E402
from snippet.model import KeyframeDescription, Snippet  # noqa: E402
from snippet.state import pose_row  # noqa: E402

DPI = 100


# -- colours and layout shared by every keyframe ------------------------------------------------------------


def edge_colours(spec: Spec) -> dict[str, str]:
    """A fixed colour per interaction category of the spec, in the spec's order (the same in every
    picture of a venue).

    >>> from dsl.spec import load_spec
    >>> colours = edge_colours(load_spec("specs/restaurant.yaml"))
    >>> colours["look at"] != colours["hold"], "walking" in colours
    (True, False)
    """
    names = [name for name, edge in spec.edges.items() if not edge.is_self]
    palette = [plt.get_cmap("tab10")(i) for i in range(10)] + [plt.get_cmap("Dark2")(i) for i in range(8)]
    palette += [plt.get_cmap("Set1")(i) for i in range(9)]
    return {name: matplotlib.colors.to_hex(palette[i % len(palette)]) for i, name in enumerate(names)}


def graph_layout(snippet: Snippet) -> dict[str, np.ndarray]:
    """Node positions for the graph panels: one layout of the union of all keyframes, so an instance
    stays in its place from keyframe to keyframe (Kamada-Kawai: deterministic)."""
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
    points = _spread(np.array([layout[n] for n in names], dtype=float))
    return {n: points[m] for m, n in enumerate(names)}


def _spread(points: np.ndarray, spacing: float = 0.5, rounds: int = 300) -> np.ndarray:
    """Push nodes apart until no two are closer than ``spacing`` (in a layout scaled to [-1, 1]), so their
    labels do not pile up; Kamada-Kawai puts the neighbours of a busy node close together.

    >>> out = _spread(np.array([[0.0, 0.0], [0.01, 0.0], [1.0, 1.0]]))
    >>> bool(np.hypot(*(out[0] - out[1])) >= 0.5 - 1e-6)
    True
    """
    if len(points) == 0:  # a snippet with no instances at all: nothing to spread
        return points.reshape(0, 2)
    points = points - points.mean(axis=0)
    extent = float(np.abs(points).max()) or 1.0
    points = points / extent
    n = len(points)
    # coincident nodes part along a fixed direction of their own, so the result does not depend on luck
    nudge = np.stack([np.cos(np.arange(n) * 2.4), np.sin(np.arange(n) * 2.4)], axis=1) * 1e-3
    for _ in range(rounds):
        delta = points[:, None, :] - points[None, :, :]
        distance = np.hypot(delta[..., 0], delta[..., 1])
        np.fill_diagonal(distance, np.inf)
        short = distance < spacing
        if not short.any():
            break
        safe = np.where(distance > 1e-9, distance, 1.0)
        direction = np.where((distance > 1e-9)[..., None], delta / safe[..., None], nudge[:, None, :] * 1e3)
        push = np.where(short, (spacing - np.minimum(distance, spacing)) / 2, 0.0)
        points = points + (direction * push[..., None]).sum(axis=1) * 0.5
    return points


# -- the graph panel -------------------------------------------------------------------------------------------


def draw_graph(ax, frame, layout: Mapping[str, np.ndarray], spec: Spec, colours: Mapping[str, str]):
    """One keyframe description: nodes at ``layout``, one arrow per interaction category."""
    categories = {name: spec.categories[name] for name in {n.category for n in frame.nodes}}
    pairs: dict[tuple[str, str], list[str]] = {}
    for u, v, category in frame.interactions():
        pairs.setdefault((u, v), []).append(category)
    for (u, v), names in pairs.items():
        for m, name in enumerate(names):
            # several categories between one pair: side by side arcs (section 4.1 merges them into one edge)
            rad = 0.12 + 0.14 * m
            ax.add_patch(patches.FancyArrowPatch(
                layout[u], layout[v], arrowstyle="-|>", mutation_scale=11, lw=1.5, color=colours.get(name, "k"),
                connectionstyle=f"arc3,rad={rad}", shrinkA=11, shrinkB=11, zorder=2))
    for node in frame.nodes:
        x, y = layout[node.id]
        colour = CHARACTER_COLOUR if categories[node.category].is_character else OBJECT_COLOUR
        # real (fixed) instances are squares, virtual ones circles (Fig. 13)
        ax.scatter([x], [y], s=260, c=colour, marker="s" if node.fixed else "o", edgecolors="white",
                   linewidths=1.5, zorder=3)
        name = node.id if node.id == node.category else f"{node.id}\n({node.category})"
        ax.text(x, y - 0.09, name, ha="center", va="top", fontsize=7, zorder=4)
        statuses = sorted(frame.statuses(node.id))
        if statuses:
            ax.text(x, y + 0.08, ", ".join(statuses), ha="center", va="bottom", fontsize=7, style="italic",
                    color="#114", zorder=4, bbox={"boxstyle": "round,pad=0.15", "fc": "#fff6bf", "ec": "#c9b458",
                                                  "lw": 0.6})
    points = np.array(list(layout.values()))
    lo, hi = points.min(0), points.max(0)
    pad = 0.3 + 0.1 * float(np.max(hi - lo))
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_xticks([])
    ax.set_yticks([])
    for side in ax.spines.values():
        side.set_visible(False)


def legend_handles(snippet: Snippet, colours: Mapping[str, str]) -> list:
    """Legend entries: the two node kinds and every interaction category the snippet uses."""
    used = sorted({c for frame in snippet.keyframes for _, _, c in frame.interactions()},
                  key=lambda c: list(colours).index(c) if c in colours else len(colours))
    handles = [Line2D([], [], marker="o", ls="", color=CHARACTER_COLOUR, label="character", markersize=8),
               Line2D([], [], marker="o", ls="", color=OBJECT_COLOUR, label="object", markersize=8)]
    if any(node.fixed for frame in snippet.keyframes for node in frame.nodes):
        handles += [Line2D([], [], marker="s", ls="", color="#777", label="real", markersize=8),
                    Line2D([], [], marker="o", ls="", color="#777", label="virtual", markersize=8)]
    handles += [Line2D([], [], color=colours.get(c, "k"), lw=2, label=c) for c in used]
    return handles


# -- the top-down panel ----------------------------------------------------------------------------------------


def paint_matplotlib(ax, marks: list[Mark]):
    """Draw marks on matplotlib axes in data coordinates."""
    for m in marks:
        if m.kind == "polygon":
            ax.add_patch(patches.Polygon(m.points, closed=True, fc=m.fill or "none", ec=m.edge or "none", lw=m.width,
                                         zorder=m.zorder))
        elif m.kind == "circle":
            ax.add_patch(patches.Circle(m.points[0], m.radius, fc=m.fill or "none", ec=m.edge or "none", lw=m.width,
                                        zorder=m.zorder))
        elif m.kind == "line":
            xs, ys = zip(*m.points, strict=True)
            ax.add_line(Line2D(xs, ys, color=m.edge, lw=m.width, solid_capstyle="butt", zorder=m.zorder))
        else:
            ha = {"l": "left", "m": "center", "r": "right"}[m.anchor[0]]
            va = {"t": "top", "m": "center", "b": "bottom"}[m.anchor[1]]
            box = {"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.75} if m.box else None
            ax.text(*m.points[0], m.text, ha=ha, va=va, fontsize=m.size, color=m.edge, zorder=m.zorder, bbox=box)


def scene_bounds(spec: Spec, categories: Mapping[str, Category], points: np.ndarray, ids: list[str],
                 margin: float = 0.5, smallest: float = 3.0) -> tuple[float, float, float, float]:
    """The part of the room to show: every instance's footprint at ``points`` (rows of x, y for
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
    lo = np.min(points - radius[:, None], axis=0) - margin
    hi = np.max(points + radius[:, None], axis=0) + margin
    for axis in range(2):
        if hi[axis] - lo[axis] < smallest:
            middle = (hi[axis] + lo[axis]) / 2
            lo[axis], hi[axis] = middle - smallest / 2, middle + smallest / 2
    lo = np.maximum(lo, (x0, y0))
    hi = np.minimum(hi, (x1, y1))
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def _setup_scene_axes(ax, spec: Spec, bounds: tuple[float, float, float, float]):
    hx, hy = spec.room_size[0] / 2, spec.room_size[1] / 2
    if spec.room.shaped:  # the floor of its own outline, the notch of an L left blank
        ax.add_patch(patches.Polygon(spec.room.outline(), closed=True, fc="#fbfbf8", ec="none", zorder=0))
    else:
        ax.add_patch(patches.Rectangle((-hx, -hy), 2 * hx, 2 * hy, fc="#fbfbf8", ec="none", zorder=0))
    for a, b in spec.room.walls().segments:  # the walls; a door is a gap between two of them
        ax.add_line(Line2D((a[0], b[0]), (a[1], b[1]), color="#666666", lw=2.5, solid_capstyle="projecting",
                           zorder=0.5))
    ax.set_xlim(bounds[0], bounds[1])
    ax.set_ylim(bounds[2], bounds[3])
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)


# -- keyframe pictures -------------------------------------------------------------------------------------------


def keyframe_handles(snippet: Snippet, colours: Mapping[str, str]) -> list:
    """The legend of every keyframe picture of ``snippet`` (its keyframe descriptions are enough)."""
    handles = legend_handles(snippet, colours)
    handles += [Line2D([], [], color=BODY_COLOUR, marker=">", ls="", label="body direction"),
                Line2D([], [], color=HEAD_COLOUR, lw=2, label="head direction"),
                Line2D([], [], color=ATTACH_COLOUR, lw=1.2, marker="o", ms=3, label="held (at the hand)"),
                patches.Patch(fc=FURNITURE_FILL, ec=CHARACTER_COLOUR, lw=2, label="occupied seat")]
    return handles


class KeyframePicture:
    """The graph of keyframe k beside its instantiated scene, with a legend underneath, drawn in two steps.

    :meth:`draw_description` draws the figure's background and the description's panel, which need only the
    keyframe descriptions (``snippet`` may have no poses yet: ``snippet run`` draws them while the solver places
    the instances); :meth:`draw_scene` then draws the scene's panel, the title and the legend over a copy of that.
    Agg paints one artist after the other into one buffer, and the figure's drawing order is patch, description,
    scene, title, legend, so the two steps give the very pixels of drawing the figure whole."""

    def __init__(self, snippet: Snippet, spec: Spec, k: int, layout, colours, handles: list):
        self.k = k
        self.fig = fig = Figure(figsize=(11, 5.5), dpi=DPI)
        self.graph_ax, self.scene_ax = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.25]})
        draw_graph(self.graph_ax, snippet.keyframes[k], layout, spec, colours)
        self.graph_ax.set_title(f"keyframe {k + 1} of {len(snippet.keyframes)}: description", fontsize=9)
        self.legend = fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 7), fontsize=7,
                                 frameon=False)
        self.title = fig.suptitle(f"{snippet.label!r}", fontsize=10)
        fig.subplots_adjust(left=0.02, right=0.98, top=0.91, bottom=0.14, wspace=0.08)
        self.canvas = FigureCanvasAgg(fig)
        self.saved = None

    def draw_description(self) -> None:
        """The background and the description's panel, kept for :meth:`draw_scene`."""
        later = (self.scene_ax, self.title, self.legend)
        for artist in later:
            artist.set_visible(False)
        renderer = self.canvas.get_renderer()
        renderer.clear()
        self.fig.draw(renderer)
        self.saved = renderer.copy_from_bbox(self.fig.bbox)
        for artist in later:
            artist.set_visible(True)

    def draw_scene(self, snippet: Snippet, spec: Spec, animation: Animation,
                   bounds: tuple[float, float, float, float], legend: dict | None = None) -> Image.Image:
        """The whole picture: the instantiated scene of keyframe k (``bounds``: the part of the room shown) over
        what :meth:`draw_description` drew (``legend``: :meth:`_draw_legend`'s, shared by a snippet's pictures)."""
        if self.saved is None:
            self.draw_description()
        k, scene_ax = self.k, self.scene_ax
        categories = _categories(snippet, spec)
        frame = snippet.keyframes[k]
        _setup_scene_axes(scene_ax, spec, bounds)
        i = int(animation.keyframe_frames[k])
        attachments = {node_id: (t.parent[i], t.anchors[i]) for node_id, t in animation.tracks.items()
                       if t.visible[i] and t.parent[i] is not None}
        rows = {node_id: pose_row(pose) for node_id, pose in snippet.poses[k].items()}
        reclines = {node_id: float(t.recline[i]) for node_id, t in animation.tracks.items()
                    if getattr(t, "recline", None) is not None and t.visible[i]}
        paint_matplotlib(scene_ax, scene_marks(categories, rows, attachments,
                                               {n.id: ", ".join(sorted(frame.statuses(n.id))) for n in frame.nodes},
                                               real=snippet.fixed_ids, reclines=reclines))
        scene_ax.set_title(f"instantiated ({snippet.venue})", fontsize=9)
        hidden = (self.fig.patch, self.graph_ax, self.legend)  # drawn before, and the legend: drawn last, below
        for artist in hidden:
            artist.set_visible(False)
        renderer = self.canvas.get_renderer()
        renderer.restore_region(self.saved)
        self.fig.draw(renderer)
        for artist in hidden:
            artist.set_visible(True)
        self._draw_legend(renderer, legend)
        return Image.fromarray(np.asarray(renderer.buffer_rgba())[..., :3].copy())

    def _draw_legend(self, renderer, kept: dict | None) -> None:
        """The legend, the figure's last artist: the same for every keyframe of a snippet, painted over the same
        pixels it gives the same pixels, so ``kept`` (one dict for a snippet's pictures) holds what it painted
        once and where, and a picture whose pixels there are those it was painted over takes them as they are.
        The first picture measures where the legend paints (every pixel it changed must lie inside the kept
        region, a margin from its edge); where it does not, or ``kept`` is None, the legend is drawn."""
        pixels = np.asarray(renderer.buffer_rgba())
        if kept and "after" in kept:
            rows, columns = kept["region"]
            if np.array_equal(pixels[rows, columns], kept["before"]):
                pixels[rows, columns] = kept["after"]
                return
        if kept is None or "after" in kept or kept.get("off"):
            self.legend.draw(renderer)
            return
        before = pixels.copy()
        self.legend.draw(renderer)
        margin = 6
        box = self.legend.get_window_extent(renderer)
        height, width = pixels.shape[:2]
        top, bottom = max(0, height - math.ceil(box.y1) - margin), min(height, height - math.floor(box.y0) + margin)
        left, right = max(0, math.floor(box.x0) - margin), min(width, math.ceil(box.x1) + margin)
        changed = np.argwhere((pixels != before).any(axis=2))
        inside = len(changed) > 0 and (changed[:, 0].min() >= top + 2 and changed[:, 0].max() < bottom - 2
                                       and changed[:, 1].min() >= left + 2 and changed[:, 1].max() < right - 2)
        if not inside:
            kept["off"] = True  # it paints beyond its box: every picture draws it
            return
        rows, columns = slice(top, bottom), slice(left, right)
        kept.update(region=(rows, columns), before=before[rows, columns].copy(), after=pixels[rows, columns].copy())


class KeyframePictures:
    """Every keyframe picture of a snippet (:class:`KeyframePicture`), the descriptions' halves drawable from its
    keyframe descriptions alone, before its poses exist."""

    def __init__(self, snippet: Snippet, spec: Spec):
        self.snippet, self.spec = snippet, spec
        self.layout = graph_layout(snippet)
        self.colours = edge_colours(spec)
        self.handles = keyframe_handles(snippet, self.colours)
        self.pictures: dict[int, KeyframePicture] = {}
        self.legend: dict = {}  # the legend painted once (KeyframePicture._draw_legend)

    def picture(self, k: int) -> KeyframePicture:
        if k not in self.pictures:
            self.pictures[k] = KeyframePicture(self.snippet, self.spec, k, self.layout, self.colours, self.handles)
        return self.pictures[k]

    def draw_descriptions(self, keyframes: Sequence[int] | None = None) -> None:
        for k in range(len(self.snippet.keyframes)) if keyframes is None else keyframes:
            self.picture(k).draw_description()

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
            image = self.picture(k).draw_scene(posed, self.spec, animation, bounds, self.legend)
            self.pictures.pop(k)  # a figure is drawn once: its memory goes back
            out.append(image)
            if done is not None:
                done(k, image)
        return out


def warm_up(spec: Spec) -> None:
    """Draw one throwaway keyframe description (two instances of the venue's first categories, unconnected): what
    matplotlib and networkx load the first time a picture is drawn (fonts, Agg's caches, the layout's optimiser)
    is loaded then, by a drawing process that waits for the keyframes (``snippet run``'s), not once they are
    there. Nothing is kept but those caches, which change no pixel of a later picture."""
    frame = KeyframeDescription.build([(f"warm-up-{i}", category) for i, category in
                                       enumerate(sorted(spec.categories)[:2])], [])
    KeyframePictures(Snippet("warm-up", spec.venue, (frame,), source="warm-up"), spec).draw_descriptions()


def keyframe_images(snippet: Snippet, spec: Spec, animation: Animation,
                    keyframes: Sequence[int] | None = None) -> list[Image.Image]:
    """Each keyframe's picture (``keyframes``: only those, by index; each picture is the same whichever are
    drawn, so two processes can share them out)."""
    return KeyframePictures(snippet, spec).images(snippet, animation, keyframes)


# -- the GIF ----------------------------------------------------------------------------------------------------


def gif_canvas(snippet: Snippet, spec: Spec, animation: Animation) -> GifCanvas:
    """What every GIF frame is painted over (:func:`app.export.frames.paint_frames`): matplotlib draws the axes,
    the room and the furniture that never changes once, as a palette image holding the marks' colours."""
    categories = _categories(snippet, spec)
    tracks = animation.tracks
    static = static_furniture(categories, animation)
    ids = [i for i, t in tracks.items() for _ in range(int(t.visible.sum()))]
    points = np.concatenate([t.positions[t.visible, :2] for t in tracks.values()])
    bounds = scene_bounds(spec, categories, points, ids)
    # the picture takes the shape of the part of the room it shows
    aspect = float(np.clip((bounds[3] - bounds[2]) / (bounds[1] - bounds[0]), 0.45, 1.3))
    dpi, width = 90, 6.4
    axes_height = 0.89 * width * aspect  # inches; 0.45 in below for the ticks, 0.55 in above for the titles
    height = axes_height + 1.0
    fig = Figure(figsize=(width, height), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.09, 0.45 / height, 0.89, axes_height / height))
    _setup_scene_axes(ax, spec, bounds)
    poses, _, labels, _ = frame_state(animation, 0)
    paint_matplotlib(ax, scene_marks(categories, poses, {}, labels, only=static, real=snippet.fixed_ids))
    fig.text(0.5, 1 - 0.45 / height, f"{snippet.label!r} ({snippet.venue})", ha="center", va="center", fontsize=8,
             color="#555555")
    canvas.draw()
    rgb = Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy())
    # frames are painted in palette mode: the background's colours plus the marks' own, one palette for
    # every frame, and no frame to quantize
    background = rgb.quantize(colors=256 - len(MARK_COLOURS), method=Image.Quantize.MEDIANCUT,
                              dither=Image.Dither.NONE)
    for colour in MARK_COLOURS:
        background.palette.getcolor(ImageColor.getrgb(colour), background)
    # the axes' map from metres to the picture's pixels (rows down)
    origin, ex, ey = ax.transData.transform([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)])
    rows = background.height
    return GifCanvas(background, np.array([origin[0], rows - origin[1]]),
                     np.array([ex[0] - origin[0], origin[1] - ex[1]]), np.array([ey[0] - origin[0], origin[1] - ey[1]]),
                     dpi,
                     str(font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans"))), static,
                     (background.width / 2, 0.2 * dpi))


def gif_frames(snippet: Snippet, spec: Spec, animation: Animation) -> list[Image.Image]:
    """Top-down frames of the animation, one per sample: :func:`gif_canvas`, then
    :func:`app.export.frames.paint_frames`."""
    return paint_frames(gif_canvas(snippet, spec, animation), snippet, spec, animation)


# -- writing a folder ---------------------------------------------------------------------------------------------


def render_files(snippet: Snippet, spec: Spec, *, gif: bool = True) -> dict[str, bytes]:
    """Every output file's name and bytes (nothing is written)."""
    animation = animate(snippet, spec, fps=GIF_FPS)
    files = picture_files(keyframe_images(snippet, spec, animation))
    if gif:
        files["snippet.gif"] = gif_bytes(gif_frames(snippet, spec, animation), GIF_FPS)
    return files


def write_folder(files: Mapping[str, bytes], out: str | os.PathLike, *, force: bool = False) -> Path:
    """Write files into a new folder ``out`` atomically, with the manifest that marks it as this project's
    (:func:`snippet.guard.write_folder`). An existing ``out`` is replaced only with ``force``, and only if this
    project wrote it and nothing else was put in it."""
    try:
        return guard.write_folder(files, out, force=force)
    except guard.FolderExists as exists:
        raise UserError(f"{exists}; pass --force to replace it") from None


# -- the command --------------------------------------------------------------------------------------------------
