"""Pictures of an instantiated snippet: keyframe figures like the paper's Fig. 3 and Fig. 8, and a GIF.

Per keyframe, the keyframe description graph (characters blue, objects red, interaction edges
coloured by category, statuses written on their nodes, a legend) beside a top-down view of the
instantiated scene (real instances of a scene file, ``fixed`` nodes, are squares in the graph and virtual
ones circles, as in the paper's Fig. 13): footprints from the spec's geometry, each character as the bands the
independent check measures (its torso solid, its legs lighter beneath: :func:`app.export.frames._body_marks`), its
body direction (a nose) and head direction (orange line from the head), held items at the hand and tied to their
holder by a line, seated characters on a seat outlined in the sitter's colour, a character lying in bed along it
(its lying body, the head at the head end; the bed outlined as a seat is). ``snippet.gif`` plays the animation of
:mod:`app.animation` top-down, pausing at each keyframe, with every instance's animation label.

``snippet render SNIPPET.json -o OUT/`` writes ``OUT/keyframes.png`` (every keyframe, in a grid),
``OUT/keyframe-NN.png`` (one per keyframe) and ``OUT/snippet.gif``. The output folder appears
complete or not at all. Same input, same bytes: PNGs and the GIF carry no timestamps or versions.

The keyframe pictures are painted with PIL (:mod:`app.export.pictures`); matplotlib draws the GIF's background
once (:func:`gif_canvas`: the axes, the room and the furniture that never moves), over which PIL paints every frame
(:func:`app.export.frames.paint_frames`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: never a window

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
from app.export.pictures import (  # noqa: E402, F401 - the keyframe pictures, named here too
    DPI,
    KeyframePicture,
    KeyframePictures,
    _spread,
    edge_colours,
    graph_layout,
    keyframe_images,
    scene_bounds,
    warm_up,
)
from dsl.spec import Spec  # noqa: E402
from snippet import guard  # noqa: E402
from snippet.errors import UserError  # noqa: E402
from snippet.model import Snippet  # noqa: E402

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
