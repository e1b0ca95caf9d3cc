"""One snippet as a library call: :func:`make_snippet` is what ``snippet run`` and ``snippet batch`` both run.

``make_snippet(activity, seed, venue=..., formats=...)`` samples keyframe descriptions, instantiates them,
animates and checks the result and draws the files of ``formats``, all in memory: the :class:`Result` holds every
file as bytes (``files``, with ``report.json``) and the report as a dict. Writing it is the caller's business
(:meth:`Result.write`, or the batch's own folder per seed).

The inputs (the generator checkpoint, the venue's spec, a real scene, the three.js inlined into the page) are
loaded once per process and kept (:func:`load`): the second call in a process, or in a batch worker, starts at
sampling. Nothing of a call is kept but those inputs, and every random stream is seeded by the call's own
``seed``, so the files of a seed are the same whatever ran before it in the process (``tests/test_batch.py``
checks this). ``report.json``'s ``timings`` are the one part that differs between runs. A ``parallel`` call (what
``snippet run`` makes, one per process) loads the model in the generator's process it forks, afresh each time.

Formats (``formats``, :func:`parse_formats`): ``keyframes`` (keyframes.json), ``snippet`` (snippet.json),
``pictures`` (keyframes.png and keyframe-NN.png), ``gif``, ``html`` (the 3D page), ``glb`` (:data:`DEFAULT`, what
``snippet run`` makes unless told), and ``bvh`` (``<character>.bvh`` each) and ``usd`` (snippet.usda); ``all`` is
every one of them. ``report.json`` is always made. The dataset-only formats (:data:`DATASET`: keyframes and
snippet) skip all drawing: no picture animation, no matplotlib, no page, no glTF; the walks are still animated,
because the independent check judges them and the report says what it found.
"""

from __future__ import annotations

import importlib
import json
import pickle
import time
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
    times each phase and says so (:class:`app.run.Phases`; default: quiet); ``parallel``: for a run that has the
    machine to itself (a batch's workers already use every core), the work in three processes (:func:`_make_forked`:
    the generator's in one forked at once, the pictures in one forked once the spec is known; the same bytes).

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
    where = {"venue": venue, "spec": spec, "model": model, "scene": scene}
    if parallel and _Forked.available():
        return _make_forked(activity, seed, formats, iterations, max_keyframes, phases, where)

    phases.start("load", LOADING)
    inputs = load(activity, html="html" in formats, **where)
    phases.done(inputs.note)
    phases.start("generate", _generating(activity, seed, inputs.scene))
    drawn = _generate(activity, seed, max_keyframes, inputs)
    phases.done(_generated(drawn, inputs))
    return _finish(activity, seed, formats, iterations, max_keyframes, phases, inputs, drawn, None)


LOADING = "loading the generator and the venue's spec"


def _generating(activity: str, seed: int, scene) -> str:
    return f"generating keyframe descriptions for {activity!r} (seed {seed})" + (" around the real scene" if scene
                                                                                  else "")


def _generated(drawn: end_to_end.Drawn, inputs: Inputs) -> str:
    """What the generate phase says it made."""
    keyframes = drawn.sample.keyframes
    instances = {node.id for frame in keyframes for node in frame.nodes}
    redrawn = f", {len(drawn.rejected)} earlier draws broke the spec's rules" if drawn.rejected else ""
    return f"{len(keyframes)} keyframes, {len(instances)} instances{redrawn}"


def _generate(activity: str, seed: int, max_keyframes: int, inputs: Inputs) -> end_to_end.Drawn:
    """The keyframes of ``seed``: the first draw of the generator that the venue's spec accepts."""
    loaded, spec_ = inputs.model, inputs.spec
    try:
        return end_to_end.draw_keyframes(loaded.trained.inference, activity, seed, max_keyframes, spec_,
                                         scene=inputs.scene)
    except UserError as error:
        raise NoFit(f"the keyframes generated for {activity!r} do not fit the {spec_.venue} spec "
                    f"({shown_path(inputs.spec_path)}): {error}", learnt=loaded.vocabulary.venue_of(activity),
                    venue=spec_.venue) from None


def _finish(activity: str, seed: int, formats: tuple[str, ...], iterations: int, max_keyframes: int,
            phases: end_to_end.Phases, inputs: Inputs, drawn: end_to_end.Drawn, drawer: _Drawer | None) -> Result:
    """:func:`make_snippet` once the keyframes are drawn (``drawer``: the second process that draws the pictures)."""
    # what animates and checks (scipy.ndimage, shapely): after the inputs, so that a bad one is refused at once
    from app.animation import animate
    from app.check import check_snippet

    loaded, spec_path, spec_, scene_ = inputs.model, inputs.spec_path, inputs.spec, inputs.scene
    quiet = phases.quiet
    sample, compiled = drawn.sample, drawn.compiled
    keyframes = Snippet(activity, spec_.venue, tuple(sample.keyframes), source=f"generated by {loaded.name}")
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
    pictures = None
    if drawer is not None:  # it animates at the GIF's rate while this process animates at the page's
        drawer.scenes(posed)
    elif drawing:
        pictures = animate(posed, spec_, fps=frames.GIF_FPS)
    motion = animate(posed, spec_)
    phases.done(f"{motion.duration:.1f} s of animation")

    phases.start("check", "checking what was made, keyframes and walks (independently of the solver)")
    verdict = check_snippet(posed, spec_, motion)
    phases.done("passed" if verdict.passed else f"{len(verdict.failures)} failures")

    files = {name: made[name] for name in ("keyframes.json", "snippet.json") if name.split(".")[0] in formats}
    posed_once: dict = {}

    def skeletons() -> dict:
        """The characters' skeletons posed over ``motion`` (:func:`app.export.skeleton.motions`): once, for the
        page, the glTF file, BVH and USD (each of which would pose them again if not given them)."""
        if not posed_once:
            from app.export import skeleton

            posed_once["motions"] = skeleton.motions(posed, spec_, motion)
        return posed_once["motions"]

    # the page and the glTF file before the pictures: a drawer draws the pictures meanwhile
    if "html" in formats:
        from app.export import viewer

        phases.start("html", "making the 3D viewer page")
        files["snippet.html"] = viewer.render_html(posed, spec_, motion, three=inputs.three,
                                                   motions=skeletons()).encode("utf-8")
        phases.done()

    if "glb" in formats:
        from app.export import gltf

        phases.start("glb", "exporting glTF")
        files["snippet.glb"] = gltf.export_glb(posed, spec_, motion, bodies=skeletons())
        phases.done()

    if "gif" in formats:
        phases.start("gif", "painting the GIF")
        if drawer is not None:  # its first frames painted here over the drawer's background, the others there
            pictures, canvas, split = drawer.gif_start()
            if split is None:  # no place to share the frames out at: the drawer paints them all
                gif = drawer.gif()
            else:
                head = frames.gif_bytes(frames.paint_frames(canvas, posed, spec_, pictures, range(split)),
                                        frames.GIF_FPS)
                gif = frames.gif_join(head, drawer.gif())
        else:
            gif = render.gif_bytes(render.gif_frames(posed, spec_, pictures), frames.GIF_FPS)
        files["snippet.gif"] = gif
        phases.done(f"{len(pictures.times)} frames")

    if "pictures" in formats:
        n = len(posed.keyframes)
        phases.start("render", f"drawing {n} keyframe pictures" + (" (in the drawing process)" if drawer else ""))
        if drawer is not None:
            files.update(drawer.pictures())
        else:
            # render's own files, so the pictures are byte for byte those of `snippet render OUT/snippet.json`
            files.update(render.picture_files(render.keyframe_images(posed, spec_, pictures)))
        phases.done()

    if any(f in formats for f in SKELETAL):
        phases.start("skeletons", "posing the characters' skeletons")
        motions = skeletons()  # posed already where the page or the glTF file is made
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


# -- three processes ------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Sampled:
    """What the report needs of the generator's sample (:class:`generator.sampling.SampleResult`), without torch."""

    keyframes: list
    log_probability: float
    stopped: str


def _make_forked(activity: str, seed: int, formats: tuple[str, ...], iterations: int, max_keyframes: int,
                 phases: end_to_end.Phases, where: dict) -> Result:
    """:func:`make_snippet` in three processes, for one run on a machine of its own (two cores: each of the run's
    stretches keeps both busy, and this process, the one every later stage waits for, never waits for torch).

    - Every refusal of a bad input is made here first, without torch (:func:`app.run.check_inputs`).
    - A forked process (:class:`_Generator`) loads the model and samples the keyframes (numpy), while this
      one imports what animates, checks and exports (scipy.ndimage, shapely), then reads the venue's spec the
      generator's process found.
    - The drawing process (:class:`_Drawer`) is forked at once too, but waits for the keyframes: then it imports
      what it draws with (matplotlib, networkx, scipy.optimize) and reads the same spec, on the core the generator's
      process leaves, while this one instantiates (imported here, matplotlib would be on every later stage's way).
    - Once the keyframes come: this process instantiates them while the drawer draws the descriptions' halves of
      the pictures; then it animates, checks, makes the page and the glTF file, paints the GIF and encodes half of
      the pictures' PNG files while the drawer draws the scenes' halves and encodes the grid's and the others'.

    Every file is made by the code and from the inputs that make it in one process, so the bytes are the same
    (the keyframes are compiled again here: :func:`constraints.compiler.compile_constraints` is deterministic)."""
    from app.scene import scene_from_dict

    three = None
    if "html" in formats:  # a missing three.js is the set-up's fault, found before any work (as load does)
        from app.export import viewer

        three = viewer.find_three()
    named = {k: str(v) if v else None for k, v in where.items()}
    given, scene_data = end_to_end.check_inputs(activity, named["venue"], named["model"], named["scene"],
                                                where["spec"])
    phases.start("load", LOADING)
    generator = _Generator.start(activity, seed, max_keyframes, where)
    drawer = None
    try:
        if "pictures" in formats:  # forked at once too: it imports what it draws with (matplotlib) itself
            drawer = _Drawer.start(given, gif="gif" in formats)
        # what this process needs after the keyframes, imported while the generator's process loads and samples
        import app.animation  # noqa: F401
        import app.check  # noqa: F401
        from app.export import frames  # noqa: F401

        for name in ("html", "glb"):
            if name in formats:
                importlib.import_module({"html": "app.export.viewer", "glb": "app.export.gltf"}[name])
        model, spec_path, note, seconds = generator.loaded()
        phases.done(note, seconds)
        spec_ = given if given is not None else end_to_end.load_spec(spec_path)
        scene_ = scene_from_dict(scene_data, spec_, named["scene"]) if named["scene"] else None
        inputs = Inputs(model, Path(spec_path), spec_, scene_, three, note)
        phases.start("generate", _generating(activity, seed, scene_))
        sample, rejected, seconds = generator.generated()
        if drawer is not None:  # its start: once the generator's process is done, a core is its own
            drawer.spec(spec_path)
        drawn = end_to_end.Drawn(sample, end_to_end.compile_constraints(spec_, sample.keyframes), rejected)
        phases.done(_generated(drawn, inputs), seconds)
        return _finish(activity, seed, formats, iterations, max_keyframes, phases, inputs, drawn, drawer)
    finally:
        generator.close()
        if drawer is not None:
            drawer.close()


# -- the other processes ---------------------------------------------------------------------------------------


class _Forked:
    """A forked process and this process's end of the pipe to it: what it sends is ``(kind, value)``, an error of
    its own ``("error", exception)``, raised here as the run's."""

    what = "forked process"

    def __init__(self, process, connection):
        self.process, self.connection = process, connection

    @staticmethod
    def available() -> bool:
        """Whether processes can be forked here (Linux: yes; elsewhere everything runs in this process)."""
        import multiprocessing

        return "fork" in multiprocessing.get_all_start_methods()

    @classmethod
    def _fork(cls, target, args: tuple, name: str):
        import multiprocessing

        context = multiprocessing.get_context("fork")
        here, there = context.Pipe()
        process = context.Process(target=target, args=(there, *args), name=name, daemon=True)
        process.start()
        there.close()
        return cls(process, here)

    def _receive(self, expected: str) -> tuple[str, object]:
        try:
            kind, value = self.connection.recv()
        except EOFError:
            raise RuntimeError(f"the {self.what} ended without the {expected} (exit code "
                               f"{self.process.exitcode})") from None
        if kind == "error":
            raise value
        return kind, value

    def close(self) -> None:
        """Ends the process: at once when the run ended before it was done (an error, Ctrl-C)."""
        self.connection.close()  # a process still waiting for its inputs reads the end of the pipe and stops
        self.process.join(timeout=2)
        if self.process.is_alive():  # still working for no one
            self.process.terminate()
            self.process.join()


def _send_error(connection, error: BaseException) -> None:
    """The forked process's error, sent to the run, which raises it as any of its own; one that would not come
    back whole (it does not pickle, or not back) in words, a user's error as a user's error."""
    try:
        pickle.loads(pickle.dumps(error))
    except Exception:  # noqa: BLE001 - any exception at all: said in words
        kind = UserError if isinstance(error, UserError) else RuntimeError
        error = kind(str(error) if kind is UserError else f"{type(error).__name__}: {error}")
    connection.send(("error", error))


class _Generator(_Forked):
    """The generator's process: forked at once, it loads the model (:func:`load`: the checkpoint read without torch,
    :mod:`generator.weights`) and samples the keyframes with numpy (:func:`_generate`), sending what it loaded
    (:meth:`loaded`) and then the sample (:meth:`generated`), while this process imports what it needs after them.
    What comes back is plain: the model as :class:`app.run.ModelInfo`, the sample as :class:`_Sampled`."""

    what = "generator's process"

    @classmethod
    def start(cls, activity: str, seed: int, max_keyframes: int, where: dict) -> _Generator:
        return cls._fork(_generate_there, (activity, seed, max_keyframes, where), "snippet-generator")

    def loaded(self) -> tuple:
        """``(model, spec path, the note saying what was loaded, seconds)``."""
        return self._receive("model")[1]

    def generated(self) -> tuple:
        """``(sample, why each earlier draw was refused, seconds)``; :class:`NoFit` where no draw fits."""
        kind, value = self._receive("keyframes")
        if kind == "nofit":
            message, learnt, venue = value
            raise NoFit(message, learnt=learnt, venue=venue)
        return value


def _generate_there(connection, activity: str, seed: int, max_keyframes: int, where: dict) -> None:
    """The generator's side of :class:`_Generator`."""
    try:
        started = time.perf_counter()
        inputs = load(activity, html=False, **where)
        connection.send(("loaded", (inputs.model.info(), inputs.spec_path, inputs.note,
                                    time.perf_counter() - started)))
        started = time.perf_counter()
        try:
            drawn = _generate(activity, seed, max_keyframes, inputs)
        except NoFit as misfit:
            connection.send(("nofit", (str(misfit), misfit.learnt, misfit.venue)))
            return
        sample = _Sampled(list(drawn.sample.keyframes), float(drawn.sample.log_probability), drawn.sample.stopped)
        connection.send(("generated", (sample, tuple(drawn.rejected), time.perf_counter() - started)))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):  # the run ended first: nothing to send
        return
    except BaseException as error:  # noqa: BLE001 - the run raises it, where it is reported as any of its own
        _send_error(connection, error)
    finally:
        connection.close()


class _Drawer(_Forked):
    """The keyframe pictures and half the GIF drawn in a forked process as their inputs become known: the
    descriptions' tiles (:meth:`app.export.pictures.KeyframePicture.draw_description`) once the keyframes are
    generated, while this process instantiates them; once they are posed, the animation at the GIF's rate and the
    GIF's background (:func:`app.export.render.gif_canvas`), sent here, then the GIF's last frames
    (:func:`app.export.frames.gif_tail`), the scenes' tiles and the pictures' PNG files, while this process animates
    at the page's rate, checks, makes the page and the glTF file and paints the GIF's first frames over that
    background (:func:`app.export.frames.paint_frames`). Each picture and frame is drawn by the code and from the
    state that draw it in one process, so the bytes are the same."""

    what = "drawing process"
    drawn: dict[str, bytes] | None = None  # the picture files, once received

    @classmethod
    def start(cls, given, *, gif: bool) -> _Drawer:
        """Forked with the run's ``given`` spec (a user's ``--spec``, read before the fork) or None: then it reads the
        venue's spec from the path :meth:`spec` sends, as this process does."""
        return cls._fork(_draw, (given, gif), "snippet-drawer")

    def spec(self, path: str | Path) -> None:
        self.connection.send(str(path))

    def descriptions(self, keyframes: Snippet) -> None:
        self.connection.send(keyframes)

    def scenes(self, posed: Snippet) -> None:
        self.connection.send(posed)

    def gif_start(self) -> tuple:
        """``(the animation at the GIF's rate, the GIF's background, the sample from which the drawer paints the
        frames, or None: it paints them all)``, the first things the drawer makes of the poses."""
        return self._receive("GIF's background")[1]

    def pictures(self) -> dict[str, bytes]:
        """The picture files (:func:`app.export.frames.picture_files`), which the drawer sends before the GIF's
        frames; its error raised here."""
        if self.drawn is None:
            self.drawn = self._receive("pictures")[1]
        return self.drawn

    def gif(self) -> bytes:
        """The GIF's frames from the split on (:func:`app.export.frames.gif_tail`), or the whole GIF's bytes where
        there is no split."""
        self.pictures()  # sent first
        return self._receive("GIF's frames")[1]


# how much of the GIF's frames `snippet run`'s main process paints (the drawer: the pictures too): where the two
# end together on make run's snippet (benchmarks/timeline_run.py: at 0.4 the run waited for the drawer's last
# frames, at 0.6 the drawer for the run's; the page and the glTF file made faster left the run more time)
GIF_SHARE = 0.55


class _Sender:
    """What a forked process sends, sent in order by a thread of its own: a send blocks once the pipe's buffer is full
    until the other end reads, and the run reads the GIF's background or its last frames only when it needs them,
    while the drawer has more to draw meanwhile."""

    def __init__(self, connection):
        import queue
        import threading

        self.connection, self.queue = connection, queue.SimpleQueue()
        self.thread = threading.Thread(target=self._run, name="snippet-drawer-sender", daemon=True)
        self.thread.start()

    def send(self, item) -> None:
        self.queue.put(item)

    def _run(self) -> None:
        while (item := self.queue.get()) is not None:
            try:
                self.connection.send(item)
            except (BrokenPipeError, EOFError, OSError):  # the run ended first: no one to send to
                return

    def close(self) -> None:
        """Once everything queued is sent."""
        self.queue.put(None)
        self.thread.join()


def _draw(connection, given, gif: bool) -> None:
    """The drawer's side of :class:`_Drawer`."""
    sender = _Sender(connection)
    try:
        path = connection.recv()  # once the keyframes are generated: the run instantiates them meanwhile
        # what it draws with, imported here while the run instantiates (before, it would share the generator's core)
        import networkx  # noqa: F401 - what lays the pictures' graphs out, with scipy.optimize
        import scipy.optimize  # noqa: F401

        from app.animation import animate
        from app.export import frames, pictures, render  # render: matplotlib, the GIF's background

        spec = given if given is not None else end_to_end.load_spec(path)  # the run reads the same file the same way
        pictures.warm_up(spec)  # the first picture's loading, before the keyframes' descriptions are drawn
        keyframes = connection.recv()
        prepared = pictures.KeyframePictures(keyframes, spec)
        prepared.draw_descriptions()
        posed = connection.recv()
        animation = animate(posed, spec, fps=frames.GIF_FPS)
        split = None
        if gif:  # what the run paints the GIF's first frames with, sent first
            canvas = render.gif_canvas(posed, spec, animation)
            split = frames.gif_split(animation, GIF_SHARE)
            sender.send(("canvas", (animation, canvas, split)))
        if posed.keyframes != keyframes.keyframes or posed.label != keyframes.label:
            prepared = pictures.KeyframePictures(posed, spec)  # not the descriptions drawn: all of it again
        # the pictures and their files, then the GIF's last frames: the run paints the first ones meanwhile, after
        # the page and the glTF file, and both end together (the files are the same whoever makes them)
        sender.send(("pictures", frames.picture_files(prepared.images(posed, animation))))
        if gif:
            if split is None:
                data = frames.gif_bytes(frames.paint_frames(canvas, posed, spec, animation), frames.GIF_FPS)
            else:
                data = frames.gif_tail(frames.paint_frames(canvas, posed, spec, animation,
                                                           range(split - 1, len(animation.times))), frames.GIF_FPS)
            sender.send(("gif", data))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):  # the run ended first: nothing to draw for
        return
    except BaseException as error:  # noqa: BLE001 - the run raises it, where it is reported as any of its own
        _send_error(sender, error)
    finally:
        sender.close()
        connection.close()
