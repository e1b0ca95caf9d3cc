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
``pictures`` (keyframes.png and keyframe-NN.png), ``gif``, ``html`` (the 3D page), ``glb`` (:data:`DEFAULT`, what
``snippet run`` makes unless told), and ``bvh`` (``<character>.bvh`` each) and ``usd`` (snippet.usda); ``all`` is
every one of them. ``report.json`` is always made. The dataset-only formats (:data:`DATASET`: keyframes and
snippet) skip all drawing: no picture animation, no matplotlib, no page, no glTF; the walks are still animated,
because the independent check judges them and the report says what it found.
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

FORMATS = ("keyframes", "snippet", "pictures", "gif", "html", "glb", "bvh", "usd")
DEFAULT = ("keyframes", "snippet", "pictures", "gif", "html", "glb")  # what `snippet run` makes unless told
DATASET = ("keyframes", "snippet")  # the dataset-only formats: no drawing at all
FORMAT_SETS = {"default": DEFAULT, "all": FORMATS, "dataset": DATASET}
SKELETAL = ("bvh", "usd")  # the formats made from the characters' skeletons (app/export/skeleton.py)
DRAWN = ("pictures", "gif")  # the formats drawn from the picture animation (render's frame rate)


def parse_formats(text: str | Iterable[str]) -> tuple[str, ...]:
    """The formats named by ``text`` (``default``, ``all``, ``dataset``, or a comma-separated list of
    :data:`FORMATS` and those sets), in :data:`FORMATS` order.

    Examples
    --------
    >>> parse_formats("dataset")
    ('keyframes', 'snippet')
    >>> parse_formats("glb,snippet")
    ('snippet', 'glb')
    >>> parse_formats("default,usd")
    ('keyframes', 'snippet', 'pictures', 'gif', 'html', 'glb', 'usd')
    >>> parse_formats("png")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    snippet.errors.UserError: unknown format 'png'; formats: default, all, dataset, keyframes, snippet, ..., bvh, usd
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
                 formats: Sequence[str] = DEFAULT, iterations: int | None = None, max_keyframes: int = 20,
                 phases: end_to_end.Phases | None = None, parallel: bool = False) -> Result:
    """Generate one snippet of ``activity`` with ``seed`` and make the files of ``formats`` (module docstring).

    ``venue`` (a shipped venue) or ``spec`` (a spec file of the venue the model learnt the activity in); ``model``:
    a checkpoint (default: the shipped one that knows ``activity``); ``scene``: a real scene file (section 7.4);
    ``iterations``: the solver's budget (default :data:`solver.pipeline.DEFAULT_ITERATIONS`); ``phases``: what
    times each phase and says so (:class:`app.run.Phases`; default: quiet); ``parallel``: draw the keyframe
    pictures in a second process, started once the inputs are loaded, while this one generates, instantiates,
    animates, checks and paints the GIF (:class:`_Drawer`; the same bytes), for a run that has the machine to
    itself (a batch's workers already use every core).

    Raises
    ------
    UserError
        Bad input (an unknown activity or venue, a spec of another venue); :class:`NoFit`: no draw of the
        generator that the venue's spec accepts.
    """
    from solver import pipeline

    formats = parse_formats(formats)
    phases = phases or end_to_end.Phases(quiet=True)
    # the solver's own default budget (the one its benchmark measures): the main job stays within its 30 s
    # with it, the pictures and the GIF taking more of the time than the solver (README, "The main job")
    iterations = iterations or pipeline.DEFAULT_ITERATIONS

    phases.start("load", "loading the generator and the venue's spec")
    inputs = load(activity, venue=venue, spec=spec, model=model, scene=scene, html="html" in formats)
    phases.done(inputs.note)
    drawer = _Drawer.start(inputs.spec, gif="gif" in formats) if parallel and "pictures" in formats else None
    try:
        return _make(activity, seed, formats, iterations, max_keyframes, phases, inputs, drawer)
    finally:
        if drawer is not None:
            drawer.close()


def _make(activity: str, seed: int, formats: tuple[str, ...], iterations: int, max_keyframes: int,
          phases: end_to_end.Phases, inputs: Inputs, drawer: _Drawer | None) -> Result:
    """:func:`make_snippet` once its inputs are loaded (``drawer``: the second process that draws the pictures)."""
    # what animates and checks (scipy.ndimage, shapely): after the inputs, so that a bad one is refused at once
    from app.animation import animate
    from app.check import check_snippet

    loaded, spec_path, spec_, scene_ = inputs.model, inputs.spec_path, inputs.spec, inputs.scene
    quiet = phases.quiet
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
    keyframes_file = dumps(snippet_to_dict(keyframes)).encode("utf-8")
    if drawer is not None:  # the descriptions' halves of the pictures, drawn while the solver places the instances
        drawer.descriptions(snippet_from_dict(json.loads(keyframes_file), "keyframes.json"))

    phases.start("instantiate", f"placing and posing every instance in the {spec_.venue} ({iterations} iterations)")
    result = end_to_end.instantiate_keyframes(compiled, seed, iterations, activity, keyframes.source, quiet,
                                              pinned=scene_.poses() if scene_ else None)
    phases.done(f"{result.satisfied}/{result.total} constraints met, {len(result.collisions)} collisions")

    made: dict[str, bytes] = {
        "keyframes.json": keyframes_file,
        "snippet.json": dumps(snippet_to_dict(result.snippet)).encode("utf-8"),
    }
    # everything after this is made from snippet.json as written (poses rounded to 1e-9), so that
    # `snippet render` / `view` / `export` of that file give these very bytes
    posed = snippet_from_dict(json.loads(made["snippet.json"]), "snippet.json")
    drawing = any(f in formats for f in DRAWN)
    render = None
    if drawing and drawer is None:
        from app.export import render  # matplotlib: only once there is something to draw, and not beside a drawer
    from app.export import frames  # the GIF's frames, painted with PIL

    phases.start("animate", "animating between keyframes")
    # the pictures and the GIF sample at render's frame rate; the page and the glTF file at animate's
    # default one, so that `snippet view` / `snippet export` of snippet.json give the same bytes
    pictures = animate(posed, spec_, fps=frames.GIF_FPS) if drawing else None
    if drawer is not None:  # the scenes' halves, drawn while this process animates, checks and paints the GIF
        drawer.scenes(posed, pictures)
    motion = animate(posed, spec_)
    phases.done(f"{motion.duration:.1f} s of animation")

    phases.start("check", "checking what was made, keyframes and walks (independently of the solver)")
    verdict = check_snippet(posed, spec_, motion)
    phases.done("passed" if verdict.passed else f"{len(verdict.failures)} failures")

    files = {name: made[name] for name in ("keyframes.json", "snippet.json") if name.split(".")[0] in formats}
    gif = None
    if "pictures" in formats:
        n = len(posed.keyframes)
        phases.start("render", f"drawing {n} keyframe pictures"
                     + (" (and the GIF beside)" if drawer is not None and "gif" in formats else ""))
        if drawer is not None:
            if "gif" in formats:  # painted here over the background the drawer drew first
                gif = frames.gif_bytes(frames.paint_frames(drawer.gif_canvas(), posed, spec_, pictures),
                                       frames.GIF_FPS)
            files.update(drawer.pictures())
        else:
            # render's own files, so the pictures are byte for byte those of `snippet render OUT/snippet.json`
            files.update(render.picture_files(render.keyframe_images(posed, spec_, pictures)))
        phases.done()

    if "gif" in formats:
        phases.start("gif", "painting the GIF")
        files["snippet.gif"] = gif if gif is not None else render.gif_bytes(render.gif_frames(posed, spec_, pictures),
                                                                              frames.GIF_FPS)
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

    if any(f in formats for f in SKELETAL):
        from app.export import skeleton

        phases.start("skeletons", "posing the characters' skeletons")
        motions = skeleton.motions(posed, spec_, motion)
        phases.done(f"{len(motions)} characters")
        if "bvh" in formats:
            from app.export import bvh

            phases.start("bvh", "exporting BVH, one file per character")
            files.update(bvh.bvh_files(motions))
            phases.done()
        if "usd" in formats:
            from app.export import usd

            phases.start("usd", "exporting USD")
            files["snippet.usda"] = usd.export_usd(posed, spec_, motion, motions=motions)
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


class _Drawer:
    """The keyframe pictures drawn in a forked process as their inputs become known: the descriptions' halves
    (:meth:`app.export.render.KeyframePicture.draw_description`) once the keyframes are generated, while this
    process instantiates them; once they are posed and animated, first the GIF's background
    (:func:`app.export.render.gif_canvas`), then the scenes' halves and the pictures' PNG files, while this process
    animates at the page's rate, checks, paints the GIF's frames over that background with PIL
    (:func:`app.export.frames.paint_frames`) and encodes the grid. Matplotlib is imported only there, beside the
    generator's sampling. Each picture and frame is drawn by the code and from the state that draw it in one
    process, so the bytes are the same. Where fork is not to be had (not on Linux), there is no drawer and
    everything is drawn here."""

    def __init__(self, process, connection):
        self.process, self.connection = process, connection

    @classmethod
    def start(cls, spec, *, gif: bool) -> _Drawer | None:
        import multiprocessing

        if "fork" not in multiprocessing.get_all_start_methods():
            return None
        context = multiprocessing.get_context("fork")
        here, there = context.Pipe()
        process = context.Process(target=_draw, args=(there, spec, gif), name="snippet-drawer", daemon=True)
        process.start()
        there.close()
        return cls(process, here)

    def descriptions(self, keyframes: Snippet) -> None:
        self.connection.send(keyframes)

    def scenes(self, posed: Snippet, animation) -> None:
        self.connection.send((posed, animation))

    def _receive(self, expected: str):
        try:
            kind, value = self.connection.recv()
        except EOFError:
            raise RuntimeError(f"the drawing process ended without the {expected} (exit code "
                               f"{self.process.exitcode})") from None
        if kind == "error":
            raise value
        return value

    def gif_canvas(self):
        """The GIF's background (:func:`app.export.render.gif_canvas`), the first thing the drawer draws."""
        return self._receive("GIF's background")

    def pictures(self) -> dict[str, bytes]:
        """The picture files (:func:`app.export.frames.picture_files`); the drawer's error raised here."""
        from app.export import frames

        singles = frames.picture_files(self._receive("pictures"), grid=False)
        return {**singles, "keyframes.png": self._receive("grid of the pictures")}

    def close(self) -> None:
        """Ends the drawer: at once when the run ended before the pictures were drawn (an error, Ctrl-C)."""
        self.connection.close()  # a drawer still waiting for its inputs reads the end of the pipe and stops
        self.process.join(timeout=2)
        if self.process.is_alive():  # still drawing what no one will read
            self.process.terminate()
            self.process.join()


def _draw(connection, spec, gif: bool) -> None:
    """The drawer's side of :class:`_Drawer`."""
    try:
        from app.export import render

        keyframes = connection.recv()
        prepared = render.KeyframePictures(keyframes, spec)
        prepared.draw_descriptions()
        posed, animation = connection.recv()
        if gif:
            connection.send(("canvas", render.gif_canvas(posed, spec, animation)))
        if posed.keyframes != keyframes.keyframes or posed.label != keyframes.label:
            prepared = render.KeyframePictures(posed, spec)  # not the descriptions drawn: all of it again
        images = prepared.images(posed, animation)
        # the pictures' own PNG files are encoded by the run, which has painted the GIF's frames by then, while
        # this process encodes the grid's: both finish together
        connection.send(("images", images))
        connection.send(("grid", render.png_bytes(render.grid_image(images))))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):  # the run ended first: nothing to draw for
        return
    except BaseException as error:  # noqa: BLE001 - the run raises it, where it is reported as any of its own
        try:
            connection.send(("error", error))
        except Exception:  # noqa: BLE001 - an exception that does not pickle: said in words
            connection.send(("error", RuntimeError(f"drawing the pictures: {type(error).__name__}: {error}")))
    finally:
        connection.close()
