"""The top-down view's marks and the GIF's frames, painted with PIL alone (no matplotlib).

:func:`scene_marks` says what the top-down view shows (footprints, each character as the bands the independent check
measures, body and head directions, held items, labels) as :class:`Mark` s in world coordinates; :class:`PilPainter`
paints them into the keyframe pictures' scenes (:mod:`app.export.pictures`) and straight into a GIF frame
(:mod:`app.export.render` draws the GIF background's static furniture with matplotlib). :func:`paint_frames` paints
every frame of the animation over the background that :func:`app.export.render.gif_canvas` draws with matplotlib once
(the axes, the room, the furniture that never changes): a process that has the background (``snippet run`` gets it
from its drawing process) paints the GIF without importing matplotlib.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageColor, ImageDraw, ImageFont

from app.animation import Animation
from constraints import geometry as geo
from dsl.spec import Category, Spec
from snippet.errors import UserError
from snippet.model import Snippet

CHARACTER_COLOUR = "#2f6fd0"  # blue nodes (Fig. 3)
OBJECT_COLOUR = "#d8413a"  # red nodes (Fig. 3)
FURNITURE_FILL = "#e9dcc6"
FURNITURE_EDGE = "#8a6f4d"
ITEM_FILL = "#f4b3ad"
HEAD_COLOUR = "#f08c00"
BODY_COLOUR = "#12326b"
FURNITURE_TEXT = "#5a4630"
TITLE = "#222222"
KEYFRAME_TITLE = "#b00020"
ATTACH_COLOUR = "#333333"
LEGS_FILL = "#a9c3ec"  # a character's bands below its torso: its legs, a sitter's knees
LEGS_Z = 2.5  # over the furniture (a sitter's knees under a table top), under the items on it
MARK_COLOURS = (CHARACTER_COLOUR, OBJECT_COLOUR, FURNITURE_FILL, FURNITURE_EDGE, ITEM_FILL, HEAD_COLOUR,
                BODY_COLOUR, ATTACH_COLOUR, FURNITURE_TEXT, TITLE, KEYFRAME_TITLE, "#ffffff", LEGS_FILL)
GIF_FPS = 10.0


def _categories(snippet: Snippet, spec: Spec) -> dict[str, Category]:
    out = {}
    for k, frame in enumerate(snippet.keyframes):
        for i, node in enumerate(frame.nodes):
            if node.category not in spec.categories:
                raise UserError(f"$.keyframes[{k}].nodes[{i}].category: {node.category!r} is not a category of "
                                f"the {spec.venue!r} spec ({spec.path})")
            out.setdefault(node.id, spec.categories[node.category])
    return out


# -- the top-down view ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Mark:
    """One thing drawn in the top-down view, in world coordinates (metres), for either painter.

    ``kind``: ``polygon`` (``points``), ``circle`` (``points[0]``, ``radius``), ``line`` (``points``)
    or ``text`` (``points[0]``, ``text``, ``size`` in points, ``anchor`` as PIL's: ``mt`` middle-top, ...).
    Widths are in points.
    """

    kind: str
    points: tuple[tuple[float, float], ...]
    zorder: float
    fill: str | None = None
    edge: str | None = None
    width: float = 1.0
    radius: float = 0.0
    text: str = ""
    size: float = 6.5
    anchor: str = "mm"
    box: bool = False


def _footprint_mark(category: Category, pose: np.ndarray, **style) -> Mark:
    shape = geo.pose_shape(geo.LocalShape.from_footprint(category.footprint), pose)
    if shape.local.centre is not None:
        return Mark("circle", (tuple(float(c) for c in shape.centre),), radius=shape.local.radius, **style)
    return Mark("polygon", tuple((float(a), float(b)) for a, b in shape.a), **style)


def scene_marks(categories: Mapping[str, Category], poses: Mapping[str, np.ndarray],
                attachments: Mapping[str, tuple[str, str]], labels: Mapping[str, str] | None = None,
                only: set[str] | None = None, real: frozenset[str] = frozenset(),
                reclines: Mapping[str, float] | None = None, kept: dict | None = None) -> list[Mark]:
    """What the top-down view shows, in drawing order: ``poses`` id -> (x, y, z, yaw, head);
    ``attachments`` child -> (parent, anchor); ``labels`` id -> text after the id (statuses or the
    animation label); ``only`` keeps the marks of some ids; ``real`` ids (a real scene's instances) are
    labelled ``(real)``; ``reclines`` id -> how far a character is laid down (1 lying in bed: drawn lying
    along it, :func:`_lying_marks`; missing: upright). ``kept``: a dict that holds each instance's marks by what
    they are made of (:func:`_instance_marks`), for a caller that asks again and again (the GIF's frames: an
    instance at rest has the same marks from frame to frame)."""
    marks: list[Mark] = []
    seats = {parent for parent, anchor in attachments.values() if anchor in ("seat", "lie")}  # beds too
    held = {child for child, (_, anchor) in attachments.items() if anchor == "hand"}
    for node_id in sorted(poses):
        if only is not None and node_id not in only:
            continue
        category, pose = categories[node_id], poses[node_id]
        text = labels.get(node_id) if labels else None
        recline = reclines.get(node_id, 0.0) if reclines else 0.0
        layer = _item_layer(node_id, categories, attachments, held) if category.kind == "item" else 0.0
        pose = np.asarray(pose, float)
        made = (text, node_id in seats, layer, recline, node_id in real)  # what its marks are made of, but the pose
        if kept is None:
            marks += _instance_marks(node_id, category, pose, *made)
            continue
        key = (node_id, tuple(pose.tolist()), *made)
        if key not in kept:
            kept[key] = _instance_marks(node_id, category, pose, *made)
        marks += kept[key]
    for child, (parent, anchor) in sorted(attachments.items()):
        if only is not None and child not in only and parent not in only:
            continue
        if anchor == "hand" and child in poses and parent in poses:  # held: tied to the holder
            c, p = poses[child], poses[parent]
            marks.append(Mark("line", ((float(p[0]), float(p[1])), (float(c[0]), float(c[1]))), 6.2,
                              edge=ATTACH_COLOUR, width=1.2))
            marks.append(Mark("circle", ((float(c[0]), float(c[1])),), 6.5, fill=ATTACH_COLOUR, radius=0.025))
    return sorted(marks, key=lambda m: m.zorder)  # stable: ties keep their order


def _instance_marks(node_id: str, category: Category, pose: np.ndarray, text: str | None, seat: bool, z: float,
                    recline: float, real: bool) -> list[Mark]:
    """One instance's marks in :func:`scene_marks` (``seat``: a sitter's seat; ``z``: an item's drawing order,
    :func:`_item_layer`; ``recline``: how far a character is laid down; ``real``: a real scene's)."""
    marks: list[Mark] = []
    x, y = float(pose[0]), float(pose[1])
    name = f"{node_id} (real)" if real else node_id
    label = name if not text or text == "idle" else f"{name}: {text}"
    if category.kind == "furniture":  # a sitter's seat: outlined in the sitter's colour
        marks.append(_footprint_mark(category, pose, zorder=1, fill=FURNITURE_FILL,
                                     edge=CHARACTER_COLOUR if seat else FURNITURE_EDGE, width=2.2 if seat else 1.0))
        front = category.sides.get("front")
        if front:  # which way it faces: its front side, drawn heavier
            world = tuple(tuple(float(v) for v in geo.to_world(geo.ArrayPoses(pose), px, py)) for px, py in front)
            marks.append(Mark("line", world, 1.1, edge=FURNITURE_EDGE, width=2.4))
        if not seat:
            marks.append(Mark("text", ((x, y),), 1.2, text=label, size=6, edge=FURNITURE_TEXT))
    elif category.kind == "item":
        marks.append(_footprint_mark(category, pose, zorder=z, fill=ITEM_FILL, edge=OBJECT_COLOUR))
        marks.append(Mark("text", ((x, y - category.radius - 0.04),), z + 0.1, text=label, size=6,
                          edge=OBJECT_COLOUR, anchor="mt", box=True))
    elif recline > 0.0 and category.lying is not None:
        marks += _lying_marks(category, pose, recline, label)
    else:
        marks += _body_marks(category, pose, label)
    return marks


def posed_band(footprint, x: float, y: float, yaw: float) -> tuple[str, tuple, float]:
    """A band's footprint (local frame, its offset included) posed at (x, y) turned by ``yaw``, as
    :func:`app.check.pose_footprint` poses it: ``("circle", (centre,), radius)`` or ``("polygon", vertices, 0)``."""
    c, s = math.cos(yaw), math.sin(yaw)
    if footprint.shape == "circle":
        ox, oy = footprint.offset
        return "circle", ((x + c * ox - s * oy, y + s * ox + c * oy),), float(footprint.radius)
    return "polygon", tuple((x + c * px - s * py, y + s * px + c * py) for px, py in footprint.polygon()), 0.0


def _inner_radius(kind: str, points: tuple, radius: float) -> tuple[tuple[float, float], float]:
    """A posed shape's centre and the radius of a disc about it that the shape holds (a polygon's: the
    nearest of its edges' lines to its vertices' mean)."""
    if kind == "circle":
        return points[0], radius
    cx, cy = (sum(p[0] for p in points) / len(points), sum(p[1] for p in points) / len(points))
    near = min(abs((bx - ax) * (cy - ay) - (by - ay) * (cx - ax)) / max(math.hypot(bx - ax, by - ay), 1e-12)
               for (ax, ay), (bx, by) in zip(points, points[1:] + points[:1], strict=True))
    return (cx, cy), near


def _body_marks(category: Category, pose: np.ndarray, label: str) -> list[Mark]:
    """An upright character (standing, walking or sitting: its bands are the same, as the independent check
    measures them, its frame at its seat's base) seen from above: each of its bands' footprints as the check poses
    it, the torso's (:attr:`dsl.spec.Category.torso`, the check's) solid in the characters' blue, the others (the
    legs, reaching forward under a table where a sitter's knees go) lighter and underneath: what is drawn
    overlapping at one band's height is what the check finds overlapping there, and a torso over another's knees is
    one above the other. Which way it faces: a dark nose inside the torso and the legs' offset; the head's disc and
    gaze from the head's anchor."""
    marks: list[Mark] = []
    x, y, body = float(pose[0]), float(pose[1]), float(pose[3])
    if not category.bands:  # no colliders declared: its footprint is its body
        kind, points, radius = posed_band(category.footprint, x, y, body)
        torso, rest = (kind, points, radius), []
    else:
        chosen = category.torso
        torso = posed_band(chosen.footprint, x, y, body)
        rest = [posed_band(b.footprint, x, y, body) for b in sorted(category.bands, key=lambda b: (b.low, b.high))
                if b is not chosen]
    for kind, points, radius in rest:
        marks.append(Mark(kind, points, LEGS_Z, fill=LEGS_FILL, edge=CHARACTER_COLOUR, width=0.8, radius=radius))
    kind, points, radius = torso
    marks.append(Mark(kind, points, 4, fill=CHARACTER_COLOUR, edge="white", radius=radius))
    (cx, cy), r = _inner_radius(kind, points, radius)
    c, si = math.cos(body), math.sin(body)
    # body direction: a dark nose inside the torso, its tip at the front rim
    nose = ((cx + 0.95 * r * c, cy + 0.95 * r * si),
            (cx + 0.4 * r * c - 0.5 * r * si, cy + 0.4 * r * si + 0.5 * r * c),
            (cx + 0.4 * r * c + 0.5 * r * si, cy + 0.4 * r * si - 0.5 * r * c))
    marks.append(Mark("polygon", nose, 5, fill=BODY_COLOUR))
    # head direction: an orange line from a small head disk at the head anchor
    hx, hy = x, y
    if category.head is not None:
        hx, hy, _ = (float(v) for v in geo.anchor_point(category.head, pose))
    gaze = body + float(pose[4])
    marks.append(Mark("circle", ((hx, hy),), 5.4, fill="white", edge=HEAD_COLOUR, width=1.2, radius=0.3 * r))
    tip = (hx + 2.4 * r * math.cos(gaze), hy + 2.4 * r * math.sin(gaze))
    marks.append(Mark("line", ((hx, hy), tip), 5.5, edge=HEAD_COLOUR, width=1.6))
    top = max(p[1] + radius for p in points) if kind == "circle" else max(p[1] for p in points)
    marks.append(Mark("text", ((x, top + 0.05),), 7, text=label, size=6.5, edge=BODY_COLOUR, anchor="mb", box=True))
    return marks


def _item_layer(node_id: str, categories: Mapping[str, Category], attachments: Mapping[str, tuple[str, str]],
                held: set[str], depth: int = 0) -> float:
    """The drawing order of an item: held ones over the rest, and one on another item's top (a glass on a tray, food
    on a plate) just over that item."""
    if node_id in held:
        return 6
    parent, anchor = attachments.get(node_id, (None, None))
    if (anchor in ("top", "surface") and parent in categories and categories[parent].kind == "item"
            and depth < len(categories)):
        return _item_layer(parent, categories, attachments, held, depth + 1) + 0.3
    return 3


def _lying_marks(category: Category, pose: np.ndarray, recline: float, label: str) -> list[Mark]:
    """A character laid down by ``recline`` (1 lying, less while it gets up or lies down) seen from above: its
    body as long as it reaches along the floor (its lying length tipped by recline × 90°) and as wide as its
    lying body, from its feet (half its lying length ahead of its position when lying) back to its head, the
    head's disk and gaze at the head end, as the 3D page and the glTF lay it down."""
    body, radius = category.lying, category.radius
    x, y, yaw = float(pose[0]), float(pose[1]), float(pose[3])
    c, si = math.cos(yaw), math.sin(yaw)
    tip = math.sin(recline * math.pi / 2)
    fx, fy = x + c * body.length / 2 * recline, y + si * body.length / 2 * recline  # the feet
    reach = max(body.length * tip, 2 * radius)  # how far back from the feet the body lies on the floor's plane
    w = body.width / 2

    def at(along: float, side: float) -> tuple[float, float]:  # back from the feet, to the left
        return (fx - c * along - si * side, fy - si * along + c * side)

    outline = (at(0.0, -w), at(0.0, w), at(reach, w), at(reach, -w))
    marks = [Mark("polygon", outline, 4, fill=CHARACTER_COLOUR, edge="white", width=1.0)]
    head = category.head.height * tip if category.head is not None else reach
    hx, hy = at(min(head, reach), 0.0 if category.head is None else category.head.offset[1])
    gaze = yaw + float(pose[4])
    marks.append(Mark("polygon", (at(0.0, -0.6 * w), at(0.0, 0.6 * w), (fx + c * 0.4 * w, fy + si * 0.4 * w)), 5,
                      fill=BODY_COLOUR))  # which way it faces: a dark nose at its feet
    marks.append(Mark("circle", ((hx, hy),), 5.4, fill="white", edge=HEAD_COLOUR, width=1.2, radius=0.32 * radius))
    marks.append(Mark("line", ((hx, hy), (hx + 1.9 * radius * math.cos(gaze), hy + 1.9 * radius * math.sin(gaze))),
                      5.5, edge=HEAD_COLOUR, width=1.6))
    marks.append(Mark("text", ((x, y + w + 0.05),), 7, text=label, size=6.5, edge=BODY_COLOUR, anchor="mb", box=True))
    return marks


class PilPainter:
    """Draw marks straight into a PIL image through an affine map (world -> pixels: ``origin`` + x ``ex`` + y
    ``ey``, :func:`app.export.render.gif_canvas` takes it from matplotlib's axes): about a hundred times faster than
    matplotlib for a GIF's hundreds of frames. ``font_path``: the text's font file (matplotlib's DejaVu Sans)."""

    def __init__(self, origin: np.ndarray, ex: np.ndarray, ey: np.ndarray, dpi: float, font_path: str):
        self.ex, self.ey = ex, ey
        self.origin = origin
        self.scale = float(np.hypot(*self.ex))  # pixels per metre
        self.points_px = dpi / 72.0
        self.font_path = font_path
        self.fonts: dict[float, ImageFont.FreeTypeFont] = {}
        self.ink: dict[str | None, int | str | None] = {}  # a colour's palette index (:meth:`inks`)
        self.boxes: dict[tuple, tuple[float, float, float, float]] = {}  # (text, size, anchor, mode) -> its bbox
        self.stamps: dict[tuple, tuple] = {}  # a text's bitmap and offset (:meth:`text`)

    @property
    def origin(self) -> np.ndarray:
        return self._origin

    @origin.setter
    def origin(self, origin: np.ndarray) -> None:
        self._origin = origin
        # the map's numbers as floats: px is called for every point of every mark of every frame
        self._map = tuple(float(v) for v in (origin[0], origin[1], self.ex[0], self.ex[1], self.ey[0], self.ey[1]))

    def px(self, point) -> tuple[float, float]:
        """The pixel of a world point: ``origin + x ex + y ey``, in that order (numpy's arithmetic on the arrays
        gives the same floats)."""
        x, y = point
        ox, oy, exx, exy, eyx, eyy = self._map
        return ox + x * exx + y * eyx, oy + x * exy + y * eyy

    def font(self, size: float):
        if size not in self.fonts:
            self.fonts[size] = ImageFont.truetype(self.font_path, max(6, int(round(size * self.points_px))))
        return self.fonts[size]

    def inks(self, image: Image.Image) -> None:
        """Use the palette indices of ``image``'s colours (a palette image whose copies are painted): PIL looks a
        colour's name up in a frame's palette at every mark, rebuilding the palette's index for every copy;
        the index is the same, the pixels too."""
        for colour in (*MARK_COLOURS, "white"):
            rgb = ImageColor.getrgb(colour)
            if rgb in image.palette.colors:  # never one the painting would add to a frame's palette
                self.ink[colour] = image.palette.getcolor(rgb, image)

    def paint(self, image: Image.Image, marks: list[Mark]):
        draw = ImageDraw.Draw(image)
        ink = self.ink
        for m in marks:
            width = max(1, int(round(m.width * self.points_px)))
            fill, edge = ink.get(m.fill, m.fill), ink.get(m.edge, m.edge)
            if m.kind == "polygon":
                draw.polygon([self.px(p) for p in m.points], fill=fill, outline=edge,
                             width=width if m.edge else 0)
            elif m.kind == "circle":
                cx, cy = self.px(m.points[0])
                r = m.radius * self.scale
                draw.ellipse((cx - r, cy - r, cx + r, cy + r), fill=fill, outline=edge,
                             width=width if m.edge else 0)
            elif m.kind == "line":
                draw.line([self.px(p) for p in m.points], fill=edge, width=width)
            else:
                # a label on a whole pixel: its bitmap is rendered once per text, not again for each place a walker's
                # label passes through (FreeType renders at the point's fraction of a pixel)
                x, y = self.px(m.points[0])
                at = (math.floor(x + 0.5), math.floor(y + 0.5))
                if m.box:
                    left, top, right, bottom = self.textbbox(draw, at, m.text, m.size, m.anchor)
                    draw.rectangle((left - 2, top - 1, right + 2, bottom + 1), fill=ink.get("#ffffff", "#ffffff"))
                self.text(draw, at, m.text, m.size, m.anchor, edge)

    def textbbox(self, draw: ImageDraw.ImageDraw, at: tuple[float, float], text: str, size: float,
                 anchor: str | None) -> tuple[float, float, float, float]:
        """``draw.textbbox(at, text, font=..., anchor=anchor)``: for one line of text, the font's box of it anchored
        at the origin (``font.getbbox``, kept per text: a label's text, size and anchor repeat over the frames, its
        place seldom) moved to ``at``."""
        if "\n" in text:
            return draw.textbbox(at, text, font=self.font(size), anchor=anchor)
        key = (text, size, anchor, draw.fontmode)
        if key not in self.boxes:
            self.boxes[key] = self.font(size).getbbox(text, draw.fontmode, anchor=anchor)
        left, top, right, bottom = self.boxes[key]
        return left + at[0], top + at[1], right + at[0], bottom + at[1]

    def text(self, draw: ImageDraw.ImageDraw, at: tuple[float, float], text: str, size: float,
             anchor: str | None, fill) -> None:
        """``draw.text(at, text, fill=fill, font=..., anchor=anchor)``, the same pixels, each text rendered once
        per fractional offset.

        What ``ImageDraw.text`` does with one line of text in a font of FreeType's: the font renders it into a
        bitmap (``font.getmask2``) that depends on the text, the font, the anchor, the draw's font mode and the
        fractional part of ``at``, which the draw then sets into the image at the integer part plus the bitmap's
        offset, in ``fill``. A label's text repeats over the frames, and a resting instance's place too: the
        bitmap is kept per text and fractional offset. A fill that is not a palette index, or a text of more than
        one line, is drawn by ``ImageDraw.text`` itself."""
        if not isinstance(fill, int) or "\n" in text:
            draw.text(at, text, fill=fill, font=self.font(size), anchor=anchor)
            return
        x, y = at
        ink = draw.draw.draw_ink(fill)
        start = (math.modf(x)[0], math.modf(y)[0])
        key = (text, size, anchor, start, draw.fontmode, ink)
        if key not in self.stamps:
            self.stamps[key] = self.font(size).getmask2(text, draw.fontmode, anchor=anchor, ink=ink, start=start)
        mask, offset = self.stamps[key]
        draw.draw.draw_bitmap((int(x) + offset[0], int(y) + offset[1]), mask, ink)


# -- the GIF --------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class GifCanvas:
    """What every GIF frame is painted over: the ``background`` (a palette image holding the marks' colours), the
    affine map from world metres to its pixels (``origin`` + x ``ex`` + y ``ey``), the ``dpi``, the text font's
    file, the furniture drawn into the background (``static``) and where the title goes."""

    background: Image.Image
    origin: np.ndarray
    ex: np.ndarray
    ey: np.ndarray
    dpi: float
    font_path: str
    static: frozenset[str]
    title_at: tuple[float, float]


def static_furniture(categories: Mapping[str, Category], animation: Animation) -> frozenset[str]:
    """The furniture that never moves nor changes its label: drawn once, into the GIF's background."""
    tracks = animation.tracks
    static = {i for i, t in tracks.items() if categories[i].kind == "furniture" and t.visible.all()
              and np.ptp(t.positions, axis=0).max() == 0 and np.ptp(t.yaw) == 0 and len(set(t.labels)) == 1}
    # a seat's outline changes with its sitter (a bed's with who lies in it): such furniture is redrawn
    static -= {p for t in tracks.values() for p, a in zip(t.parent, t.anchors, strict=True) if a in ("seat", "lie")}
    return frozenset(static)


def frame_state(animation: Animation, i: int):
    """Sample ``i`` of the animation as :func:`scene_marks` takes it: poses, attachments, labels, reclines."""
    tracks = animation.tracks
    poses = {node_id: np.array([*t.positions[i], t.yaw[i], t.head[i]]) for node_id, t in tracks.items()
             if t.visible[i]}
    attachments = {node_id: (t.parent[i], t.anchors[i]) for node_id, t in tracks.items()
                   if t.visible[i] and t.parent[i] is not None and t.parent[i] in poses}
    labels = {node_id: tracks[node_id].labels[i] for node_id in poses}
    reclines = {node_id: float(tracks[node_id].recline[i]) for node_id in poses
                if getattr(tracks[node_id], "recline", None) is not None}
    return poses, attachments, labels, reclines


def paint_frames(canvas: GifCanvas, snippet: Snippet, spec: Spec, animation: Animation,
                 samples: range | None = None) -> list[Image.Image]:
    """Top-down frames of the animation, one per sample (``samples``: only those, a frame the same whichever
    others are painted), each the rest of the scene painted over a copy of the canvas's background
    (:class:`PilPainter`)."""
    categories = _categories(snippet, spec)
    background, static = canvas.background, canvas.static
    painter = PilPainter(canvas.origin, canvas.ex, canvas.ey, canvas.dpi, canvas.font_path)
    painter.inks(background)
    frames = []
    previous = None
    kept: dict = {}  # each instance's marks, by what they are made of: the same from frame to frame at rest
    for i in range(len(animation.times)) if samples is None else samples:
        poses, attachments, labels, reclines = frame_state(animation, i)
        k = animation.keyframe_at(i)
        # a held keyframe's frames are all alike (its time is when it is reached), so they merge into one
        # long GIF frame: the pause
        if k is not None:
            heading = f"t = {animation.keyframe_times[k]:4.1f} s   keyframe {k + 1} / {len(animation.keyframe_times)}"
        else:
            heading = f"t = {animation.times[i]:4.1f} s   transition"
        # what a frame shows, all of it: a frame like the one before is that frame again, not painted twice
        shown = (heading, sorted((node_id, tuple(pose.tolist())) for node_id, pose in poses.items()),
                 sorted(attachments.items()), sorted(labels.items()), sorted(reclines.items()))
        if previous is not None and shown == previous[0]:
            frames.append(previous[1])
            continue
        image = background.copy()
        painter.paint(image, scene_marks(categories, poses, attachments, labels, only=set(poses) - static,
                                         real=snippet.fixed_ids, reclines=reclines, kept=kept))
        title = painter.ink.get(KEYFRAME_TITLE if k is not None else TITLE, KEYFRAME_TITLE if k is not None else TITLE)
        ImageDraw.Draw(image).text(canvas.title_at, heading, fill=title, font=painter.font(10), anchor="mm")
        frames.append(image)
        previous = (shown, image)
    return frames


def gif_bytes(frames: list[Image.Image], fps: float) -> bytes:
    """An endlessly looping GIF of palette frames (as :func:`gif_frames` paints them), repeated frames
    merged into longer ones."""
    indexed, durations = [], []
    step = int(round(1000 / fps))
    previous = None
    for image in frames:
        data = image.tobytes()
        if data == previous:
            durations[-1] += step
            continue
        previous = data
        indexed.append(image)
        durations.append(step)
    buffer = io.BytesIO()
    indexed[0].save(buffer, format="GIF", save_all=True, append_images=indexed[1:], duration=durations, loop=0,
                    optimize=False, disposal=1)
    return buffer.getvalue()


def gif_split(animation: Animation, share: float) -> int | None:
    """Where two processes can share a GIF's frames out (:func:`gif_tail`): the first sample from ``share`` of the
    animation on that, like the sample before it, is a transition's (their titles' times differ, so their frames
    do: neither merges into the other); None where there is none."""
    n = len(animation.times)
    for i in range(max(1, int(share * n)), n):
        if animation.keyframe_at(i) is None and animation.keyframe_at(i - 1) is None:
            return i
    return None


def _gif_blocks(data: bytes) -> list[tuple[int, int, int]]:
    """The blocks of a GIF file after its header and global colour table: ``(kind, start, end)`` each, ``kind``
    the introducer (0x21 an extension, whose label is the next byte; 0x2C an image; 0x3B the trailer)."""
    if data[:6] not in (b"GIF87a", b"GIF89a"):
        raise ValueError("not a GIF file")
    packed = data[10]
    at = 13 + (3 << ((packed & 7) + 1) if packed & 0x80 else 0)
    blocks = []
    while at < len(data):
        kind, start = data[at], at
        if kind == 0x3B:
            blocks.append((kind, start, at + 1))
            break
        if kind == 0x21:
            at += 2
        elif kind == 0x2C:
            local = data[at + 9]
            at += 10 + (3 << ((local & 7) + 1) if local & 0x80 else 0) + 1  # and the LZW code size
        else:
            raise ValueError(f"a GIF block of kind {kind:#x} at byte {at}")
        while data[at]:  # data sub-blocks, each its length first, to an empty one
            at += data[at] + 1
        at += 1
        blocks.append((kind, start, at))
    return blocks


def gif_tail(frames: list[Image.Image], fps: float) -> bytes:
    """The frames after ``frames[0]`` of :func:`gif_bytes` of a GIF whose frame before them is ``frames[0]`` (and
    differs from ``frames[1]``), as that GIF's bytes hold them: each frame is written as its change from the one
    before, so a process that paints the GIF's last frames writes their part of the file (:func:`gif_join`)."""
    if len(frames) < 2 or frames[0].tobytes() == frames[1].tobytes():
        raise ValueError("a GIF's tail starts at a frame unlike the one before it")
    data = gif_bytes(frames, fps)
    blocks = _gif_blocks(data)
    controls = [start for kind, start, _ in blocks if kind == 0x21 and data[start + 1] == 0xF9]
    return data[controls[1]:blocks[-1][1]]  # from the second frame's graphic control to the trailer


def gif_join(head: bytes, tail: bytes) -> bytes:
    """A GIF of :func:`gif_bytes` ``head``'s frames, then those of :func:`gif_tail` ``tail``'s: the bytes of the
    GIF of all of them."""
    if not head.endswith(b";"):
        raise ValueError("a GIF's head ends with its trailer")
    return head[:-1] + tail + b";"


def png_bytes(image: Image.Image) -> bytes:
    """The PNG file of ``image`` as every picture of the project is encoded: the same image, the same bytes."""
    buffer = io.BytesIO()
    # no text chunks, no time stamp; zlib's fastest level: half the CPU of its default for 10% more bytes (the
    # pictures painted with PIL: still a quarter smaller than the matplotlib ones at the default level)
    image.save(buffer, format="PNG", optimize=False, compress_level=1)
    return buffer.getvalue()


# -- the pictures' files -------------------------------------------------------------------------------------


def grid_image(images: list[Image.Image], columns: int = 2) -> Image.Image:
    """Keyframe pictures side by side, ``columns`` to a row, on white."""
    width, height = images[0].size
    rows = math.ceil(len(images) / columns)
    columns = min(columns, len(images))
    sheet = Image.new("RGB", (columns * width, rows * height), "white")
    for m, image in enumerate(images):
        sheet.paste(image, ((m % columns) * width, (m // columns) * height))
    return sheet


def picture_name(k: int) -> str:
    """The file name of keyframe ``k``'s picture (from 0): ``keyframe-01.png`` for the first."""
    return f"keyframe-{k + 1:02d}.png"


def picture_files(images: list[Image.Image], *, grid: bool = True) -> dict[str, bytes]:
    """The keyframe pictures as files: ``keyframe-NN.png`` each, and ``keyframes.png`` (all of them in a grid;
    not with ``grid=False``: :func:`png_bytes` of :func:`grid_image`)."""
    files = {picture_name(k): png_bytes(image) for k, image in enumerate(images)}
    if grid:
        files["keyframes.png"] = png_bytes(grid_image(images))
    return files
