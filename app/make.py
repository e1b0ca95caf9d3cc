"""One snippet as a library call: :func:`make_snippet` is what ``snippet run`` and ``snippet batch`` both run.

``make_snippet(activity, seed, venue=..., formats=...)`` samples keyframe descriptions, instantiates them,
animates and checks the result and draws the files of ``formats``, all in memory: the :class:`Result` holds every
file as bytes (``files``, with ``report.json``) and the report as a dict. Writing it is the caller's business
(:meth:`Result.write`, or the batch's own folder per seed).

The inputs (the generator checkpoint, the venue's spec, a real scene, the three.js inlined into the page) are
loaded once per process and kept (:func:`load`): the second call in a process, or in a batch worker, starts at
sampling. Nothing of a call is kept but those inputs, and every random stream is seeded by the call's own
``seed``, so the files of a seed are the same whatever ran before it in the process (``tests/test_batch.py``
checks this). ``report.json``'s ``timings`` are the one part that differs between runs.

Formats (``formats``, :func:`parse_formats`): ``keyframes`` (keyframes.json), ``snippet`` (snippet.json),
``pictures`` (keyframes.png and keyframe-NN.png), ``gif``, ``html`` (the 3D page), ``glb``; ``report.json`` is
always made. The dataset-only formats (:data:`DATASET`: keyframes and snippet) skip all drawing: no picture
animation, no matplotlib, no page, no glTF; the walks are still animated, because the independent check judges
them and the report says what it found.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from app import run as end_to_end
from snippet.errors import UserError
from snippet.io import dumps, snippet_from_dict, snippet_to_dict
from snippet.model import Snippet
from snippet.resources import shown_path

FORMATS = ("keyframes", "snippet", "pictures", "gif", "html", "glb")
DATASET = ("keyframes", "snippet")  # the dataset-only formats: no drawing at all
FORMAT_SETS = {"all": FORMATS, "dataset": DATASET}
DRAWN = ("pictures", "gif")  # the formats drawn from the picture animation (render's frame rate)


def parse_formats(text: str | Iterable[str]) -> tuple[str, ...]:
    """The formats named by ``text`` (``all``, ``dataset``, or a comma-separated list of :data:`FORMATS` and
    those two), in :data:`FORMATS` order.

    Examples
    --------
    >>> parse_formats("dataset")
    ('keyframes', 'snippet')
    >>> parse_formats("glb,snippet")
    ('snippet', 'glb')
    >>> parse_formats("png")
    Traceback (most recent call last):
    ...
    snippet.errors.UserError: unknown format 'png'; formats: all, dataset, keyframes, snippet, pictures, gif, html, glb
    """
    names = [n.strip() for n in text.split(",")] if isinstance(text, str) else list(text)
    chosen: set[str] = set()
    for name in names:
        if name in FORMAT_SETS:
            chosen.update(FORMAT_SETS[name])
        elif name in FORMATS:
            chosen.add(name)
        else:
            raise UserError(f"unknown format {name!r}; formats: {', '.join([*FORMAT_SETS, *FORMATS])}")
    if not chosen:
        raise UserError(f"no format given; formats: {', '.join([*FORMAT_SETS, *FORMATS])}")
    return tuple(f for f in FORMATS if f in chosen)


# -- the inputs, loaded once per process ----------------------------------------------------------------------


@dataclass(frozen=True)
class Inputs:
    """What every snippet of one activity starts from (:func:`app.run.load_inputs`), and the note saying so."""

    model: object  # app.run._Model
    spec_path: Path
    spec: object  # dsl.spec.Spec
    scene: object | None  # app.scene.Scene
    three: Path | None  # three.js's package folder, where the page is made
    note: str


_LOADED: dict[tuple, Inputs] = {}


def _fingerprint(*paths: str | Path | None) -> tuple:
    """Each file's path, modification time and size: a kept input is read again once its file changed."""
    out = []
    for path in paths:
        if path is None:
            continue
        try:
            stat = Path(path).stat()
            out.append((str(path), stat.st_mtime_ns, stat.st_size))
        except OSError:
            out.append((str(path), None, None))  # load_inputs says what is wrong with it
    return tuple(out)


def load(activity: str, *, venue: str | None = None, spec: str | Path | None = None, model: str | Path | None = None,
         scene: str | Path | None = None, html: bool = True) -> Inputs:
    """The inputs of ``activity``, read the first time a process asks for them and kept for every later call with
    the same arguments. ``html``: three.js is needed (the page is made); a missing one is the set-up's fault,
    found before any work."""
    from snippet.resources import shipped_models, specs_folder

    models = [model] if model else shipped_models()
    specs = [spec] if spec else sorted(specs_folder().glob("*.yaml"))
    key = (activity, venue, str(spec) if spec else None, str(model) if model else None, str(scene) if scene else None,
           html, _fingerprint(*models, *specs, scene))
    if key not in _LOADED:
        three = None
        if html:
            from app.export import viewer

            three = viewer.find_three()
        loaded_model, spec_path, loaded_spec, loaded_scene = end_to_end.load_inputs(
            activity, venue, str(model) if model else None, str(scene) if scene else None, spec)
        _LOADED[key] = Inputs(loaded_model, Path(spec_path), loaded_spec, loaded_scene, three,
                              end_to_end.loaded_note(loaded_model, spec_path, loaded_scene))
    return _LOADED[key]


# -- one snippet ----------------------------------------------------------------------------------------------


class NoFit(UserError):
    """No draw of the generator fits the venue's spec; ``learnt``: the venue the model learnt the activity in,
    ``venue``: the spec's (where they differ, the other venue is why)."""

    def __init__(self, message: str, *, learnt: str, venue: str):
        super().__init__(message)
        self.learnt, self.venue = learnt, venue


@dataclass(frozen=True)
class Result:
    """One snippet: every file as bytes (``report.json`` among them), the report, and what the summary prints."""

    activity: str
    seed: int
    files: dict[str, bytes]
    report: dict
    lines: list[str] = field(repr=False)
    verdict: object = field(repr=False)  # app.check.Verdict

    def write(self, out: str | Path, *, force: bool = False) -> Path:
        """The folder ``out`` with every file, complete or not at all (:func:`app.run.write_folder`)."""
        return end_to_end.write_folder(self.files, Path(out), force=force)


def make_snippet(activity: str, seed: int, *, venue: str | None = None, spec: str | Path | None = None,
                 model: str | Path | None = None, scene: str | Path | None = None,
                 formats: Sequence[str] = FORMATS, iterations: int | None = None, max_keyframes: int = 20,
                 phases: end_to_end.Phases | None = None, parallel: bool = False) -> Result:
    """Generate one snippet of ``activity`` with ``seed`` and make the files of ``formats`` (module docstring).

    ``venue`` (a shipped venue) or ``spec`` (a spec file of the venue the model learnt the activity in); ``model``:
    a checkpoint (default: the shipped one that knows ``activity``); ``scene``: a real scene file (section 7.4);
    ``iterations``: the solver's budget (default :data:`solver.pipeline.DEFAULT_ITERATIONS`); ``phases``: what
    times each phase and says so (:class:`app.run.Phases`; default: quiet); ``parallel``: draw the GIF and some
    of the keyframe pictures in a second process (:class:`_Beside`; the same bytes), for a run that has the
    machine to itself (a batch's workers already use every core).

    Raises
    ------
    UserError
        Bad input (an unknown activity or venue, a spec of another venue); :class:`NoFit`: no draw of the
        generator that the venue's spec accepts.
    """
    from solver import pipeline

    formats = parse_formats(formats)
    phases = phases or end_to_end.Phases(quiet=True)
    quiet = phases.quiet
    # the solver's own default budget (the one its benchmark measures): the main job stays within its 30 s
    # with it, the pictures and the GIF taking more of the time than the solver (README, "The main job")
    iterations = iterations or pipeline.DEFAULT_ITERATIONS

    phases.start("load", "loading the generator and the venue's spec")
    inputs = load(activity, venue=venue, spec=spec, model=model, scene=scene, html="html" in formats)
    loaded, spec_path, spec_, scene_ = inputs.model, inputs.spec_path, inputs.spec, inputs.scene
    phases.done(inputs.note)
    # what animates and checks (scipy.ndimage, shapely): after the inputs, so that a bad one is refused at once
    from app.animation import animate
    from app.check import check_snippet

    phases.start("generate", f"generating keyframe descriptions for {activity!r} (seed {seed})"
                 + (" around the real scene" if scene_ else ""))
    try:
        drawn = end_to_end.draw_keyframes(loaded.trained.model, activity, seed, max_keyframes, spec_, scene=scene_)
    except UserError as error:
        raise NoFit(f"the keyframes generated for {activity!r} do not fit the {spec_.venue} spec "
                    f"({shown_path(spec_path)}): {error}", learnt=loaded.vocabulary.venue_of(activity),
                    venue=spec_.venue) from None
    sample, compiled = drawn.sample, drawn.compiled
    keyframes = Snippet(activity, spec_.venue, tuple(sample.keyframes), source=f"generated by {loaded.name}")
    redrawn = f", {len(drawn.rejected)} earlier draws broke the spec's rules" if drawn.rejected else ""
    phases.done(f"{len(sample.keyframes)} keyframes, {len(keyframes.instance_ids)} instances{redrawn}")

    phases.start("instantiate", f"placing and posing every instance in the {spec_.venue} ({iterations} iterations)")
    result = end_to_end.instantiate_keyframes(compiled, seed, iterations, activity, keyframes.source, quiet,
                                              pinned=scene_.poses() if scene_ else None)
    phases.done(f"{result.satisfied}/{result.total} constraints met, {len(result.collisions)} collisions")

    made: dict[str, bytes] = {
        "keyframes.json": dumps(snippet_to_dict(keyframes)).encode("utf-8"),
        "snippet.json": dumps(snippet_to_dict(result.snippet)).encode("utf-8"),
    }
    # everything after this is made from snippet.json as written (poses rounded to 1e-9), so that
    # `snippet render` / `view` / `export` of that file give these very bytes
    posed = snippet_from_dict(json.loads(made["snippet.json"]), "snippet.json")
    drawing = any(f in formats for f in DRAWN)
    render = None
    if drawing:
        from app.export import render  # matplotlib: only once there is something to draw

    phases.start("animate", "animating between keyframes")
    # the pictures and the GIF sample at render's frame rate; the page and the glTF file at animate's
    # default one, so that `snippet view` / `snippet export` of snippet.json give the same bytes
    pictures = animate(posed, spec_, fps=render.GIF_FPS) if drawing else None
    motion = animate(posed, spec_)
    phases.done(f"{motion.duration:.1f} s of animation")

    phases.start("check", "checking what was made, keyframes and walks (independently of the solver)")
    verdict = check_snippet(posed, spec_, motion)
    phases.done("passed" if verdict.passed else f"{len(verdict.failures)} failures")

    files = {name: made[name] for name in ("keyframes.json", "snippet.json") if name.split(".")[0] in formats}
    beside = _Beside(posed, spec_, pictures) if parallel and "pictures" in formats and "gif" in formats else None
    if "pictures" in formats:
        n = len(posed.keyframes)
        phases.start("render", f"drawing {n} keyframe pictures" + (" (and the GIF beside)" if beside else ""))
        # render's own files, so the pictures are byte for byte those of `snippet render OUT/snippet.json`
        if beside is not None:
            images = beside.keyframe_images()
        else:
            images = render.keyframe_images(posed, spec_, pictures)
        files.update(render.picture_files(images))
        phases.done()

    if "gif" in formats:
        phases.start("gif", "painting the GIF")
        files["snippet.gif"] = beside.gif() if beside else render.gif_bytes(render.gif_frames(posed, spec_, pictures),
                                                                            render.GIF_FPS)
        phases.done(f"{len(pictures.times)} frames")

    if "html" in formats:
        from app.export import viewer

        phases.start("html", "making the 3D viewer page")
        files["snippet.html"] = viewer.render_html(posed, spec_, motion, three=inputs.three).encode("utf-8")
        phases.done()

    if "glb" in formats:
        from app.export import gltf

        phases.start("glb", "exporting glTF")
        files["snippet.glb"] = gltf.export_glb(posed, spec_, motion)
        phases.done()

    lines = end_to_end.keyframe_lines(posed.keyframes)
    timings = {**phases.seconds, "total": phases.total()}  # the total up to here: writing the folder is not in it
    report = end_to_end.build_report(activity=activity, venue=spec_.venue, seed=seed, model=loaded,
                                     spec_path=spec_path, drawn=drawn, max_keyframes=max_keyframes,
                                     result=result, iterations=iterations, lines=lines, files=files,
                                     timings=timings, versions=end_to_end.versions(inputs.three), verdict=verdict,
                                     motion=motion, scene=scene_)
    files["report.json"] = dumps(report).encode("utf-8")
    return Result(activity, seed, files, report, lines, verdict)


# -- the second core --------------------------------------------------------------------------------------------

_BESIDE: tuple | None = None  # what a forked drawer draws from: (snippet, spec, animation), inherited, not sent


def _draw_beside(keyframes: Sequence[int]) -> tuple[bytes, list]:
    from app.export import render

    posed, spec, pictures = _BESIDE
    gif = render.gif_bytes(render.gif_frames(posed, spec, pictures), render.GIF_FPS)
    return gif, render.keyframe_images(posed, spec, pictures, keyframes)


class _Beside:
    """The GIF and the last keyframe pictures, drawn in a forked process while this one draws the first
    pictures: a GIF frame costs about a tenth of a keyframe picture, so the split gives each side about half
    the drawing. Each picture and frame is drawn as it would be alone (the same code, the same state), so the
    bytes are those of one process. Where fork is not to be had (not on Linux), it all runs here."""

    FRAMES_PER_PICTURE = 10  # GIF frames costing about one picture (serve food 0: 464 frames 4.3 s, 11 pictures 10.2 s)

    def __init__(self, posed, spec, pictures):
        import multiprocessing

        self.posed, self.spec, self.pictures = posed, spec, pictures
        n = len(posed.keyframes)
        gif_cost = len(pictures.times) / self.FRAMES_PER_PICTURE
        self.split = min(max(int(round((n + gif_cost) / 2)), 1), n)  # this process draws pictures [0, split)
        self.future = self.pool = None
        if "fork" not in multiprocessing.get_all_start_methods():
            return
        from concurrent.futures import ProcessPoolExecutor

        global _BESIDE
        _BESIDE = (posed, spec, pictures)
        try:
            self.pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"))
            self.future = self.pool.submit(_draw_beside, range(self.split, n))  # forks now, with _BESIDE set
        finally:
            _BESIDE = None

    def keyframe_images(self) -> list:
        from app.export import render

        if self.future is None:
            return render.keyframe_images(self.posed, self.spec, self.pictures)
        mine = render.keyframe_images(self.posed, self.spec, self.pictures, range(self.split))
        self.gif_data, theirs = self._result()
        return mine + theirs

    def gif(self) -> bytes:
        from app.export import render

        if self.future is None:
            return render.gif_bytes(render.gif_frames(self.posed, self.spec, self.pictures), render.GIF_FPS)
        return self.gif_data

    def _result(self):
        try:
            return self.future.result()
        finally:
            self.pool.shutdown(wait=True)
