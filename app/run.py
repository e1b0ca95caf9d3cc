"""``snippet run``: the main job end to end — an activity label in, a folder with the snippet in every form out.

``snippet run --activity "serve food" -o OUT/`` samples a keyframe description sequence with the default
model that knows the label (section 5; ``--model`` for another checkpoint), places and poses every instance
with the venue's shipped spec (section 6.2; the venue is the one the model learnt the label in, ``--venue``
picks another shipped spec), and writes::

    OUT/keyframes.json     the generated keyframe descriptions (snippet format, no poses)
    OUT/snippet.json       the instantiated snippet (poses per keyframe)
    OUT/report.json        constraints met, collisions, seeds, model and spec files with their SHA-256,
                           the solver's budget, versions, the SHA-256 of every other file, and timings
    OUT/keyframes.png      every keyframe's graph beside its top-down scene (Fig. 3 / Fig. 8), in a grid
    OUT/keyframe-NN.png    the same, one picture per keyframe
    OUT/snippet.gif        the animation between keyframes, top-down
    OUT/snippet.html       the self-contained 3D viewer (no network needed)
    OUT/snippet.glb        glTF 2.0 binary for Blender, Unity or any engine

Each file is what the single-purpose command makes from the one before it: ``snippet instantiate
OUT/keyframes.json --spec SPEC --seed N --iterations I`` gives ``snippet.json``, and ``snippet render`` /
``view`` / ``export`` of ``snippet.json`` give the pictures, the page and the glTF file.

Determinism: the same arguments, model and spec give byte-identical files. The one exception is the
``timings`` entry of ``report.json`` (seconds per phase); everything else in the report is deterministic, so
``{k: v for k, v in report.items() if k != "timings"}`` can be compared across runs.

Every file is built in memory and written into a temporary folder beside ``OUT``, which is renamed into
place when complete: a failed or interrupted run leaves the previous state (no ``OUT``, or the old one
untouched). An existing ``OUT`` is replaced only with ``--force``.
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from app.scene import SceneError, locks_for, scene_from_dict
from constraints.compiler import CompiledConstraints, check_descriptions, compile_constraints
from dsl.spec import load_spec
from generator.header import check_model_file, labels_of, shipped_model_for
from snippet import guard
from snippet.errors import UserError
from snippet.io import read_json
from snippet.model import KeyframeDescription
from snippet.progress import ProgressBar
from snippet.resources import known_venues, shipped_spec, shown_path
from solver.pipeline import instantiate

if TYPE_CHECKING:  # generator.sampling is imported when a run samples
    from generator.sampling import SampleResult

REPORT_FORMAT = "activity-snippets/run-report"
REPORT_VERSION = 1
# the page and the glTF file before the pictures: where a drawing process draws those, this one makes these meanwhile
PHASES = ("load", "generate", "instantiate", "animate", "check", "html", "glb", "gif", "render", "write")
# a run whose formats ask for BVH or USD poses the characters' skeletons and writes them, before it writes the folder
SKELETAL_PHASES = ("skeletons", "bvh", "usd")
ALL_PHASES = (*PHASES[:-1], *SKELETAL_PHASES, PHASES[-1])


def phases_for(formats) -> tuple[str, ...]:
    """The phases a run of ``formats`` counts in its progress lines: :data:`PHASES`, and the skeletons' where BVH
    or USD is asked for.

    >>> phases_for(("snippet", "usd"))[-4:]
    ('render', 'skeletons', 'usd', 'write')
    """
    skeletal = [name for name in SKELETAL_PHASES[1:] if name in formats]
    return (*PHASES[:-1], *(["skeletons", *skeletal] if skeletal else []), PHASES[-1])
# the checker's kinds that report.json lists as collisions: instances in one another, at keyframes or walking
COLLISION_KINDS = ("collision", "walker-collision", "walker-clearance")
MAX_DRAWS = 10  # samples drawn for one the venue's spec accepts (see draw_accepted)
SUMMARY_FAILURES = 8  # the check's failures the summary lists (report.json has every one)
LINE_WIDTH = 110  # the summary's keyframe lines are cut to this width
VERSIONED = ("activity-snippets", "numpy", "scipy", "torch", "matplotlib", "pillow", "pygltflib")
T = TypeVar("T")


# -- what happened, per keyframe ------------------------------------------------------------------------------


def keyframe_lines(keyframes: Sequence[KeyframeDescription], width: int = LINE_WIDTH) -> list[str]:
    """One line per keyframe saying what changed from the keyframe before (the first: how many instances
    and what they do).

    New instances are marked ``+id`` (with the category where the id does not say it), vanished ones
    ``-id``; then, for each instance that starts a status or an interaction, its new statuses and
    ``category target`` pairs. A keyframe that only ends relations says which (``ends: ...``). Lines
    longer than ``width`` are cut with ``…``.

    Examples
    --------
    >>> g1 = KeyframeDescription.build([("w", "waiter"), ("t", "table")], [("w", "w", "walking")])
    >>> g2 = KeyframeDescription.build([("w", "waiter"), ("t", "table"), ("m", "menu")],
    ...                                [("w", "w", "standing"), ("w", "t", "on the side of"), ("w", "m", "hold")])
    >>> g3 = KeyframeDescription.build([("w", "waiter"), ("t", "table"), ("m", "menu")],
    ...                                [("w", "w", "standing"), ("w", "t", "on the side of")])
    >>> for line in keyframe_lines([g1, g2, g3]):
    ...     print(line)
    2 instances; w: walking
    +m (menu); w: standing, hold m, on the side of t
    ends: w hold m
    """
    lines = []
    previous = KeyframeDescription.build([], [])
    for frame in keyframes:
        before_nodes = {n.id for n in previous.nodes}
        now_nodes = {n.id for n in frame.nodes}
        if previous.nodes:
            parts = [f"+{_named(n)}" for n in frame.nodes if n.id not in before_nodes]
            parts += [f"-{n.id}" for n in previous.nodes if n.id not in now_nodes]
            head = ", ".join(parts)
        else:  # the first keyframe (or one after an empty one): what is there is in the pictures
            head = f"{len(frame.nodes)} instance{'s' if len(frame.nodes) != 1 else ''}" if frame.nodes else ""
        old = {(u, v, c) for u, v, c in _relations(previous)}
        new = [(u, v, c) for u, v, c in _relations(frame) if (u, v, c) not in old]
        changes = []
        for node in frame.nodes:
            mine = [c if u == v else f"{c} {v}" for u, v, c in new if u == node.id]
            if mine:
                changes.append(f"{node.id}: {', '.join(mine)}")
        line = "; ".join(x for x in (head, "; ".join(changes)) if x)
        if not changes:
            kept = {(u, v, c) for u, v, c in _relations(frame)}
            ended = [f"{u} {c}" if u == v else f"{u} {c} {v}" for u, v, c in _relations(previous)
                     if (u, v, c) not in kept and u in now_nodes]
            tail = f"ends: {', '.join(ended)}" if ended else "" if head or not previous.nodes else "no change"
            line = "; ".join(x for x in (line, tail) if x) or "empty"
        lines.append(line if len(line) <= width else line[:width - 1] + "…")
        previous = frame
    return lines


def _named(node) -> str:
    """A node's id, with its category unless the id already says it (the generator's ``customer-3``)."""
    if node.id.replace("-", " ").replace("_", " ").startswith(node.category):
        return node.id
    return f"{node.id} ({node.category})"


def _relations(frame: KeyframeDescription) -> list[tuple[str, str, str]]:
    """(source, target, category) of every edge of a keyframe, statuses (self edges) first per source."""
    out = []
    for e in sorted(frame.edges, key=lambda e: (e.source, not e.is_self, e.target)):
        out.extend((e.source, e.target, c) for c in sorted(e.categories))
    return out


# -- the report -------------------------------------------------------------------------------------------------


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def versions(three: Path | None = None) -> dict[str, str]:
    """The versions of Python, of the packages whose code makes the files and of the three.js inlined
    into the page (``three``: its package folder)."""
    out = {"python": platform.python_version()}
    for name in VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    if three is not None:
        try:
            out["three"] = json.loads((three / "package.json").read_text(encoding="utf-8"))["version"]
        except (OSError, ValueError, KeyError):
            out["three"] = "unknown"
    return out


def _round(x: float, digits: int = 9) -> float:
    value = round(float(x), digits)
    return 0.0 if value == 0 else value


def build_report(*, activity, venue, seed, model, spec_path, drawn, max_keyframes, result, iterations,
                 lines, files, timings, versions, verdict, motion=None, scene=None) -> dict:
    """``report.json``: everything but ``timings`` is deterministic for the same inputs.

    ``constraints`` and ``unmet`` are the solver's own account (its costs within their tolerances);
    ``plausibility`` and ``collisions`` are the independent check's (:func:`app.check.check_snippet`), which is
    what the run's verdict is. ``animation`` says what the walks between keyframes could not do (``motion``:
    :class:`app.animation.Animation`): a way blocked, a clearance not kept."""
    per_frame = [{"satisfied": 0, "total": 0} for _ in result.snippet.keyframes]
    for r in result.report:
        per_frame[r.constraint.frame]["total"] += 1
        per_frame[r.constraint.frame]["satisfied"] += int(r.satisfied)
    return {
        "format": REPORT_FORMAT, "version": REPORT_VERSION,
        "activity": activity, "venue": venue,
        "seeds": {"generator": seed, "solver": seed},
        "model": {"file": shown_path(model.path), "sha256": model.sha256, "name": model.name,
                  "venue_of_activity": model.vocabulary.venue_of(activity)},
        "spec": {"file": shown_path(spec_path), "sha256": _sha256(spec_path.read_bytes())},
        **({"scene": {"file": shown_path(Path(scene.path)), "sha256": _sha256(Path(scene.path).read_bytes()),
                      "real": sorted(scene.ids)}} if scene is not None else {}),
        "generation": {"keyframes": len(drawn.sample.keyframes), "stopped": drawn.sample.stopped,
                       "max_keyframes": max_keyframes, "temperature": 1.0,
                       "log_probability": _round(drawn.sample.log_probability, 6),
                       "draws": len(drawn.rejected) + 1, "rejected": list(drawn.rejected)},
        "solver": {"backend": result.backend, "stages": result.n_stages, "iterations": iterations,
                   "iterations_run": result.nit, "evaluations": result.nfev, "stop_reason": result.stop_reason,
                   "cost": _round(result.fun),
                   "collisions": [{"keyframe": c.frame + 1, "a": c.a, "b": c.b, "depth": _round(c.depth, 6)}
                                  for c in result.collisions]},
        "constraints": {"satisfied": result.satisfied, "total": result.total},
        "plausibility": verdict.to_dict(),
        **({"animation": {"duration": _round(motion.duration, 6), "clearance": motion.clearance,
                          "problems": [p.to_dict() for p in motion.problems]}} if motion is not None else {}),
        "collisions": [f.to_dict() for f in verdict.failures if f.kind in COLLISION_KINDS],
        "unmet": [{"keyframe": r.constraint.frame + 1, "u": r.constraint.u, "v": r.constraint.v,
                   "edge": r.constraint.edge, "template": r.constraint.template, "kind": r.constraint.kind,
                   "cost": _round(r.cost)}
                  for r in sorted(result.unmet, key=lambda r: (r.constraint.frame, r.constraint.edge,
                                                               r.constraint.u, r.constraint.v))],
        "keyframes": [{"keyframe": k + 1, "what": line, **per_frame[k]} for k, line in enumerate(lines)],
        "files": {name: _sha256(data) for name, data in sorted(files.items())},
        "versions": versions,
        "timings": {name: round(seconds, 3) for name, seconds in timings.items()},
    }


# -- progress and the summary ---------------------------------------------------------------------------------


class Phases:
    """Times each phase and says on stderr what it is doing (nothing with ``quiet``)."""

    def __init__(self, quiet: bool, stream=None, names: tuple[str, ...] = PHASES):
        self.quiet, self.names = quiet, names
        self.stream = stream or sys.stderr
        self.seconds: dict[str, float] = {}
        self.started = time.perf_counter()

    def start(self, name: str, what: str) -> None:
        self.name, self.t0 = name, time.perf_counter()
        if not self.quiet:
            self.stream.write(f"[{self.names.index(name) + 1}/{len(self.names)}] {what}\n")
            self.stream.flush()

    def done(self, note: str = "", seconds: float | None = None) -> None:
        """The phase ended; ``seconds``: how long it took where another process timed it (else since :meth:`start`)."""
        seconds = time.perf_counter() - self.t0 if seconds is None else seconds
        self.seconds[self.name] = seconds
        if not self.quiet:
            self.stream.write(f"      {seconds:.1f} s{f': {note}' if note else ''}\n")
            self.stream.flush()

    def total(self) -> float:
        return time.perf_counter() - self.started


def summary(out: Path, report: dict, lines: list[str], seconds: float, verdict=None) -> str:
    """The one screen printed at the end of a run: what happened per keyframe, the solver's constraints, the
    independent check's verdict (``verdict``, :class:`app.check.Verdict`), times and files."""
    c = report["constraints"]
    g = report["generation"]
    rows = [f"{report['activity']!r} in the {report['venue']} — {g['keyframes']} keyframes "
            f"({'the model ended it' if g['stopped'] == 'terminated' else 'cut at --max-keyframes'}), "
            f"model {report['model']['name']}, seed {report['seeds']['generator']}"]
    if g["draws"] > 1:
        rows.append(f"  (sample {g['draws']} of the seed: the earlier ones broke the spec's rules, see report.json "
                    "generation.rejected)")
    for k, (line, frame) in enumerate(zip(lines, report["keyframes"], strict=True)):
        rows.append(f"  {k + 1:2d} [{frame['satisfied']:3d}/{frame['total']:<3d}] {line}")
    rows.append(f"constraints met (the solver's costs): {c['satisfied']}/{c['total']} "
                f"({c['satisfied'] / max(c['total'], 1):.1%})")
    if verdict is not None:
        from app.check import format_verdict  # shapely and scipy: not for a run refused before any work

        rows.append(format_verdict(verdict, limit=SUMMARY_FAILURES))
    problems = report.get("animation", {}).get("problems", [])
    if problems:
        kinds = ", ".join(f"{kind} {n}" for kind, n in sorted(Counter(p["kind"] for p in problems).items()))
        rows.append(f"walks: {len(problems)} could not keep clear ({kinds}; report.json animation.problems)")
    timings = report["timings"]
    rows.append(f"time: {seconds:.1f} s (" + ", ".join(f"{name} {timings[name]:.1f}" for name in ALL_PHASES
                                                    if name in timings) + ")")
    names = sorted(report["files"]) + ["report.json"]
    pictures = [n for n in names if n.startswith("keyframe-")]
    shown = [n for n in names if not n.startswith("keyframe-")]
    if pictures:
        shown.append(f"{pictures[0]} … {pictures[-1]}" if len(pictures) > 1 else pictures[0])
    rows.append(f"wrote {out}/: {', '.join(shown)}")
    if "snippet.html" in report["files"]:
        rows.append(f"open {out}/snippet.html in a browser to watch it in 3D")
    return "\n".join(rows)


# -- the command --------------------------------------------------------------------------------------------------


class _Model:
    """The generator used, with the file it came from and that file's SHA-256."""

    def __init__(self, trained, path: Path):
        self.trained = trained
        self.path = path
        self.sha256 = _file_sha256(path)

    @property
    def name(self) -> str:
        return self.trained.name

    @property
    def vocabulary(self):
        return self.trained.vocabulary

    def info(self) -> ModelInfo:
        """What the report says of the model, without its weights (no torch to unpickle it)."""
        return ModelInfo(self.path, self.sha256, self.name, self.vocabulary)


@dataclass(frozen=True)
class ModelInfo:
    """A :class:`_Model` without its weights: what a process that samples nothing needs of it (the report's
    file, SHA-256 and name, the vocabulary's venues)."""

    path: Path
    sha256: str
    name: str
    vocabulary: object  # generator.vocabulary.GeneratorVocabulary


def _file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def check_output(out: Path, force: bool) -> None:
    """Before any work: the output folder must be new, or one this project wrote, replaceable with ``--force``
    (:func:`snippet.guard.check_output_folder`: its place writable, its name one the file system takes)."""
    try:
        guard.check_output_folder(out, force)
    except guard.FolderExists as exists:
        raise UserError(f"{exists}; pass --force to replace it") from None


def check_model(activity: str, model_path: str | None) -> None:
    """An activity no model knows, found in the checkpoints' headers before torch is imported (seconds)."""
    if model_path:
        check_model_file(model_path)
        labels = labels_of(model_path)
        if labels is not None and activity not in labels:
            raise UserError(f"unknown activity {activity!r}; {model_path} knows: {', '.join(repr(x) for x in labels)}")
    else:
        shipped_model_for(activity)


def _load_model(activity: str, model_path: str | None) -> _Model:
    """The model :func:`check_model` has found, loaded for sampling (numpy, no torch: :mod:`generator.weights`)."""
    from generator.checkpoint import default_model_for, load_model

    if model_path:
        trained = load_model(model_path)
        if activity not in trained.labels:
            raise UserError(f"unknown activity {activity!r}; {model_path} knows: "
                            f"{', '.join(repr(x) for x in trained.labels)}")
    else:
        trained = default_model_for(activity)  # an unknown label lists every shipped model's labels
    return _Model(trained, Path(trained.path))


def _spec_path(venue: str, learnt: str | None = None) -> Path:
    """The shipped spec of ``venue``; ``learnt`` says where the venue came from when the user did not name it."""
    if venue not in known_venues():
        if learnt:
            raise UserError(f"{learnt} venue {venue!r}, which has no shipped spec; pass --spec with your spec of "
                            f"it (venue: {venue!r}), or --venue, one of: {', '.join(known_venues())}")
        raise UserError(f"unknown venue {venue!r}; shipped venues: {', '.join(known_venues())} "
                        "(or pass --spec with your own spec file)")
    return shipped_spec(venue)


def match_venue(spec, learnt: str, what: str) -> None:
    """A spec the user gave must be of the venue the model learnt its activity in (``learnt``, from the
    checkpoint's vocabulary); ``what`` says what learnt it (``the model learnt 'nurse rounds' in``)."""
    if spec.venue != learnt:
        raise UserError(f"{spec.path}: the spec is of venue {spec.venue!r}, but {what} venue {learnt!r}; give the "
                        f"spec whose venue: is {learnt!r}")


def check_inputs(activity: str, venue: str | None, model_path: str | None, scene_path: str | None,
                 spec_file: str | Path | None = None):
    """The refusals :func:`load_inputs` makes before torch is imported, in its order: ``--venue`` with ``--spec``,
    a mistake in the user's spec, an unknown venue, a missing or broken scene file, an activity no model knows
    (:func:`check_model`). Returns ``(the user's spec or None, the scene file's data or None)``."""
    if venue and spec_file:
        raise UserError("give --venue (a shipped venue) or --spec (a spec file), not both")
    given = None
    if spec_file:
        given = load_spec(spec_file)  # a mistake in the user's spec, before the models are read
    elif venue:
        _spec_path(venue)  # an unknown venue, before the models are read
    scene_data = read_json(scene_path, SceneError) if scene_path else None  # a missing or broken file, too
    check_model(activity, model_path)
    return given, scene_data


def load_inputs(activity: str, venue: str | None, model_path: str | None, scene_path: str | None,
                spec_file: str | Path | None = None):
    """What ``snippet run`` and ``snippet play`` start from: ``(model, spec path, spec, scene or None)``.

    The model is ``model_path`` or the shipped one that knows ``activity``; the spec is ``spec_file`` (the
    user's own venue: it must be of the venue the model learnt the activity in), or the shipped one of
    ``venue``, or of the venue the model learnt the activity in; the scene, read and checked against both
    (categories the model does not know, real instances the activity never has), before any work.
    """
    given, scene_data = check_inputs(activity, venue, model_path, scene_path, spec_file)
    model = _load_model(activity, model_path)
    learnt = model.vocabulary.venue_of(activity)
    if given is not None:
        match_venue(given, learnt, f"the model learnt {activity!r} in")
        spec_path, spec = Path(spec_file), given
    else:
        spec_path = _spec_path(venue or learnt, None if venue else f"the model learnt {activity!r} in")
        spec = load_spec(spec_path)
    scene = None
    if scene_path:
        from generator.sampling import Sampler

        scene = scene_from_dict(scene_data, spec, str(scene_path))
        Sampler(model.trained.inference, activity).check(scene.partial_graph(), f"{scene_path}: the real scene")
    return model, spec_path, spec, scene


def loaded_note(model: _Model, spec_path: Path, scene) -> str:
    """The line that says what :func:`load_inputs` loaded."""
    return (f"model {shown_path(model.path)}, spec {shown_path(spec_path)}"
            + (f", real scene {scene.path} ({len(scene.nodes)} instances)" if scene else ""))




class Refused(UserError):
    """A drawn sample that is not used; the message says why (the spec compiler's, or the caller's own)."""


class AllRefused(UserError):
    """Every draw of :func:`draw_accepted` was refused; ``reasons`` says why, one per draw, the first first."""

    def __init__(self, reasons: Sequence[str]):
        super().__init__(reasons[0])
        self.reasons = tuple(reasons)


def draw_accepted(draw: Callable[[], SampleResult], accept: Callable[[SampleResult], T],
                  draws: int = MAX_DRAWS) -> tuple[SampleResult, T, tuple[str, ...]]:
    """Draw again until a sample is accepted: ``draw()`` at most ``draws`` times, each sample given to
    ``accept``, which returns what it makes of it or raises :class:`Refused` (:func:`spec_accepts`: the venue's
    spec does not compile it). Returns ``(sample, what accept made, why each earlier draw was refused)``.

    The generator can sample a description the venue's rules forbid (an item held by one character and inside a
    pot in the same keyframe: an instance attached to two parents); such a sample cannot be instantiated
    (section 6.1.3), so it is drawn again from the same seeded sampler: deterministic, and the first draw is what
    the sampler gives first (``snippet generate --seed``).

    Raises
    ------
    AllRefused
        No draw was accepted.
    """
    rejected: list[str] = []
    for _ in range(draws):
        sample = draw()
        try:
            return sample, accept(sample), tuple(rejected)
        except Refused as refusal:
            rejected.append(str(refusal))
    raise AllRefused(rejected)


def spec_accepts(spec, keyframes: Sequence[KeyframeDescription]) -> CompiledConstraints:
    """The constraints of ``keyframes`` in the venue of ``spec`` (:func:`constraints.compiler.compile_constraints`);
    :class:`Refused` with the compiler's message where the spec does not accept them."""
    try:
        compiled = compile_constraints(spec, keyframes)
        check_descriptions(spec, keyframes)
    except UserError as error:
        raise Refused(str(error)) from None
    return compiled


@dataclass(frozen=True)
class Drawn:
    """The keyframes ``snippet run`` instantiates: the first sample the venue's spec compiles."""

    sample: SampleResult
    compiled: CompiledConstraints
    rejected: tuple[str, ...]  # why each earlier draw was refused (the spec compiler's message)


def draw_keyframes(model, activity: str, seed: int, max_keyframes: int, spec, draws: int = MAX_DRAWS,
                   scene=None) -> Drawn:
    """Sample keyframe descriptions until one compiles against ``spec`` (:func:`draw_accepted`); at most
    ``draws`` samples.

    ``scene``: a real scene (:class:`app.scene.Scene`, section 7.4), the partial first keyframe whose
    instances and relations the generator keeps and never acts for (:func:`app.scene.locks_for`).

    A sample with an empty keyframe (no instances: nothing to place) is drawn again too. The report records
    every rejected draw.

    Raises
    ------
    UserError
        No draw compiles; the message is the first draw's problem and the number of draws.
    """
    from generator.sampling import Sampler

    sampler = Sampler(model, activity, seed, 1.0)
    init, locks = (scene.partial_graph(), locks_for(scene, spec)) if scene is not None else (None, None)

    def draw() -> SampleResult:
        return sampler.sample(max_keyframes, init, locks=locks) if locks else sampler.sample(max_keyframes)

    def accept(sample: SampleResult) -> CompiledConstraints:
        empty = next((k for k, frame in enumerate(sample.keyframes) if not frame.nodes), None)
        if empty is not None:  # nothing to place or show: a degenerate sample, drawn again like a misfit
            raise Refused(f"keyframe {empty + 1} of the sample has no instances")
        return spec_accepts(spec, sample.keyframes)

    try:
        return Drawn(*draw_accepted(draw, accept, draws))
    except AllRefused as refused:
        first = refused.reasons[0]
        raise UserError(f"{first} (and {draws - 1} more draws failed too)" if draws > 1 else first) from None


def instantiate_keyframes(compiled, seed: int, iterations: int, label: str, source: str, quiet: bool, pinned=None):
    bar = None if quiet else ProgressBar(iterations, "      solving")
    offset = {"2d": 0}

    def on_progress(p):
        if bar is not None:
            if p.stage == "2d":
                offset["2d"] = p.iteration
            bar.update(p.iteration + (offset["2d"] if p.stage == "3d" else 0), f"{p.stage} best {p.best:.3f}")

    result = instantiate(compiled, backend="anneal", stages=2, seed=seed, iterations=iterations,
                         callback=on_progress, label=label, source=source, pinned=pinned)
    if bar is not None:
        bar.close()
    return result


def write_folder(files: dict[str, bytes], out: Path, *, force: bool) -> Path:
    """Write ``files`` as the folder ``out``, complete or not at all (:func:`snippet.guard.write_folder`),
    creating the folders above it first (``-o out/serve-food`` on a fresh checkout). Nothing of matplotlib: a run
    whose pictures a drawing process drew never imports it."""
    parent = out.parent if str(out.parent) else Path(".")
    created = [p for p in [parent, *parent.parents] if not p.exists()]
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UserError(f"{out}: cannot create {parent}: {error.strerror or error}") from None
    try:
        try:
            return guard.write_folder(files, out, force=force)
        except guard.FolderExists as exists:
            raise UserError(f"{exists}; pass --force to replace it") from None
    except BaseException:
        for folder in created:  # innermost first: only the folders this run made, and only if still empty
            try:
                folder.rmdir()
            except OSError:
                break
        raise
