"""The command adapters: one function per ``snippet`` command, from the parsed arguments to the library and back.

This is the only module that reads an argparse namespace or names a command-line flag; everything it calls takes
plain values. Each adapter prints what it wrote and returns the exit code; a user's mistake is a
:class:`~snippet.errors.UserError`, which :func:`app.cli.main` prints as one message with exit code 2.

The packages behind the commands that need torch (the generator), matplotlib (the pictures), or the animation,
the check and the exports (scipy.ndimage, shapely) are imported inside those adapters, and only once the command's
inputs are known to be there and well formed, so that ``snippet compile``, the data commands and every refusal of a
bad input start without them (well under half a second: ``tests/test_startup.py`` checks what is imported). An
activity no model knows is found in the checkpoints' headers without torch (:mod:`generator.header`).
"""

from __future__ import annotations

import hashlib
import json
import signal
import sys
import time
from pathlib import Path

from dsl.describe import describe_categories, describe_rules, describe_templates
from dsl.spec import load_spec
from snippet import guard
from snippet.errors import DataError, UserError
from snippet.guard import check_output_file
from snippet.io import (
    atomic_write_bytes,
    atomic_write_text,
    dumps,
    edge_place,
    read_json,
    read_snippet,
    write_snippet,
)
from snippet.model import Snippet
from snippet.progress import ProgressBar
from snippet.resources import shipped_spec, shown_path
from snippet.text import format_table

MAX_CONSTRAINTS = 10_000  # constraint instances of one keyframe file (1,136 for 64 instances in 8 keyframes: 45 s)


def run_main(args) -> int:
    """``snippet run --activity LABEL [--venue V] [--seed N] [--model M] [--iterations N] [--formats F] [--force]
    -o OUT/``: one :func:`app.make.make_snippet`, written as the folder ``OUT``."""
    from app import run as end_to_end
    from app.make import NoFit, make_snippet, parse_formats

    out = Path(args.output)
    formats = parse_formats(getattr(args, "formats", None) or "default")
    end_to_end.check_output(out, args.force)
    phases = end_to_end.Phases(args.quiet, names=end_to_end.phases_for(formats))
    try:
        made = make_snippet(args.activity, args.seed, venue=args.venue, spec=args.spec, model=args.model,
                            scene=args.scene, formats=formats, iterations=args.iterations,
                            max_keyframes=args.max_keyframes, phases=phases, parallel=True)
    except NoFit as error:
        hint = (f"; the model learnt {args.activity!r} in the {error.learnt}: leave out --venue or pass --venue "
                f"{error.learnt!r}" if error.learnt != error.venue else "; try another --seed")
        raise UserError(f"{error}{hint}") from None
    phases.start("write", f"writing {out}/")
    made.write(out, force=args.force)
    phases.done()
    print(end_to_end.summary(out, made.report, made.lines, phases.total(), made.verdict))
    return 0


def batch(args) -> int:
    """``snippet batch --activity L [--venue V | --spec S] --count N | --seeds A:B -o DIR [--formats F]
    [--workers K] [--ray auto|ADDRESS]``: one snippet per seed (:func:`app.batch.run_batch`); exit 1 where a seed
    failed twice."""
    from app import batch as many
    from app.make import parse_formats

    formats = parse_formats(args.formats)
    seeds = _seeds(args.count, args.seeds)
    absolute = {name: str(Path(value).resolve()) if value else None
                for name, value in (("spec", args.spec), ("model", args.model), ("scene", args.scene))}
    for name, value in absolute.items():
        if value and not Path(value).is_file():
            raise UserError(f"--{name} {getattr(args, name)}: no such file")
    job = many.Job(args.activity, venue=args.venue, formats=formats, iterations=args.iterations,
                   max_keyframes=args.max_keyframes, **absolute)
    _check_inputs(job)
    out = Path(args.output)
    try:
        summary = many.run_batch(job, seeds, out, workers=args.workers, ray=args.ray, niceness=args.nice,
                                 progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"interrupted: {out} holds only complete snippets; run the same command again to take it up",
              file=sys.stderr)
        raise
    print(many.summary_table(summary, out))
    return 1 if summary.failed else 0


def _seeds(count: int | None, seeds: str | None) -> list[int]:
    """``--count N`` (seeds 0 to N-1) or ``--seeds A:B`` (A to B-1)."""
    import re

    if seeds is None:
        return list(range(count))
    match = re.fullmatch(r"\s*(\d+)\s*:\s*(\d+)\s*", seeds)
    low, high = (int(match.group(1)), int(match.group(2))) if match else (0, -1)
    if not match or not low < high <= 2**32:
        raise UserError(f"--seeds {seeds}: expected A:B, seeds A to B-1, with 0 <= A < B <= {2**32}")
    return list(range(low, high))


def _check_inputs(job) -> None:
    """A mistake in the activity, venue, spec, model or scene, said once here before any worker starts."""
    from app.make import load

    load(job.activity, venue=job.venue, spec=job.spec, model=job.model, scene=job.scene, html="html" in job.formats)


def play(args) -> int:
    """``snippet play --activity LABEL [--venue V] [--model CKPT] [--scene ROOM.json] [--seed N] [--port P]``."""
    # what animates, checks and exports (scipy.ndimage, shapely): only the commands that do it load it
    from app import run as end_to_end

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    activity = args.activity
    say("loading the generator and the venue's spec")
    model, spec_path, spec, scene = end_to_end.load_inputs(activity, args.venue, args.model, args.scene, args.spec)
    say(f"  {end_to_end.loaded_note(model, spec_path, scene)}")

    # the server (http.server) and the session: only `snippet play` needs them; the session samples with numpy
    # (generator.inference), no torch and no thread pool of its own
    from app.interactive.play import HOST, PlayServer
    from app.interactive.session import Session

    say(f"starting {activity!r} in the {spec.venue} (seed {args.seed})")
    session = Session(model.trained, spec, activity, seed=args.seed, scene=scene, player=args.player)
    try:
        server = PlayServer(session, args.port, log=sys.stderr)
    except OSError as error:
        raise UserError(f"cannot listen on {HOST}:{args.port}: {error.strerror or error}") from None
    print(f"playing {activity!r} in the {spec.venue} as {session.player}: open {server.url} (Ctrl-C to stop)",
          flush=True)

    def stop(signum, frame):  # SIGTERM (a service manager, `kill`) ends the game as Ctrl-C does
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, stop)
    # SIGINT (Ctrl-C) stops the game even where the process was started with it ignored (a non-interactive
    # shell's background job, `nohup ... &`, whose children inherit SIG_IGN and then never stopped on it)
    previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        say(f"stopped after {len(session.keyframes)} keyframes")
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)
        server.server_close()
    return 0


def render(args) -> int:
    """``snippet render SNIPPET.json -o OUT/ [--spec SPEC.yaml] [--force] [--no-gif]``."""
    from app import run as end_to_end

    snippet = args.read if getattr(args, "read", None) is not None else read_snippet(args.snippet)
    if snippet.poses is None:
        raise UserError(f"{args.snippet}: $.poses: this file has keyframe descriptions but no poses; instantiate "
                        f"it first: snippet instantiate {args.snippet} --spec SPEC.yaml -o SNIPPET.json")
    out = Path(args.output)
    end_to_end.check_output(out, args.force)  # before any work: new, or a folder snippet wrote, and writable
    spec = load_spec(args.spec if args.spec else shipped_spec(snippet.venue))
    if spec.venue != snippet.venue:
        raise UserError(f"{args.snippet}: $.venue: the snippet is for venue {snippet.venue!r}, the spec "
                        f"({spec.path}) for {spec.venue!r}")
    from app.export.gltf import check_within_reach

    check_within_reach(snippet, spec, args.snippet)  # a pose kilometres away would overflow the drawing
    from app.export import render as pictures  # matplotlib: once the input is known good, and only to draw

    try:
        files = pictures.render_files(snippet, spec, gif=not args.no_gif)
    except UserError as error:
        raise UserError(f"{args.snippet}: {error}") from None
    pictures.write_folder(files, out, force=args.force)
    print(f"wrote {out}/: " + ", ".join(sorted(files)))
    return 0


def _file_to_write(path: str) -> Path:
    """Before any work: an output file of a command (``-o``), which must be new or a regular file, in a place
    this process can write (:func:`snippet.guard.check_output_file`: never a folder, a device or a FIFO)."""
    return check_output_file(path, DataError)


def export(args) -> int:
    """``snippet export SNIPPET -o OUT [--format glb|bvh|usd] [--spec SPEC] [--keyframes-only] [--force]``.

    ``glb``: ``OUT`` is the .glb file; ``usd``: a .usda (text), .usdc or .usd file; ``bvh``: a folder, one
    ``<character>.bvh`` per character, written whole or not at all."""
    # what animates, checks and exports (scipy.ndimage, shapely): only the commands that do it load it
    from app import run as end_to_end
    from app.export import gltf

    kind = args.format
    if kind == "usd":
        from app.export import usd

        suffix = Path(args.output).suffix.lower()
        if suffix not in usd.FORMATS:
            raise UserError(f"-o {args.output}: a USD file's name ends in {', '.join(usd.FORMATS)} "
                            "(.usda text, .usdc binary)")
    if kind == "bvh":
        output = Path(args.output)
        if output.suffix.lower() == ".bvh":
            raise UserError(f"-o {args.output}: --format bvh writes a folder, one <character>.bvh per character; "
                            "name the folder (e.g. -o out/bvh)")
        end_to_end.check_output(output, args.force)  # before any work: new, or a folder snippet wrote
    else:
        output = _file_to_write(args.output)
    snippet, spec = gltf.load_posed(args.snippet, args.spec)
    from app.animation import animate  # scipy: once the input is known good
    samples = gltf.keyframe_samples(snippet, spec=spec) if args.keyframes_only else animate(snippet, spec)
    if kind == "glb":
        data = gltf.export_glb(snippet, spec, samples)
        atomic_write_bytes(output, data)
        print(f"wrote {output} ({len(data) / 1e3:.0f} kB: {len(samples.tracks)} instances, {len(snippet.keyframes)} "
              f"keyframes, {len(samples.times)} samples over {float(samples.times[-1]):.1f} s)")
        return 0
    from app.export import skeleton

    motions = skeleton.motions(snippet, spec, samples)
    if kind == "usd":
        data = usd.export_usd(snippet, spec, samples, suffix=suffix, motions=motions)
        atomic_write_bytes(output, data)
        print(f"wrote {output} ({len(data) / 1e3:.0f} kB: {len(motions)} skinned characters, "
              f"{len(samples.tracks) - len(motions)} objects, {len(samples.times)} time codes over "
              f"{float(samples.times[-1]):.1f} s, z-up, metres)")
        return 0
    from app.export import bvh

    files = bvh.bvh_files(motions)
    if not files:
        raise UserError(f"{args.snippet}: the snippet has no characters: a BVH file is a character's motion")
    end_to_end.write_folder(files, output, force=args.force)
    rate = bvh.evenly_sampled(samples.times)[1]
    print(f"wrote {output}/: {', '.join(sorted(files))} ({len(samples.times)} frames at {rate:g} per second, "
          "y-up, centimetres)")
    return 0


def view(args) -> int:
    """``snippet view SNIPPET -o FILE.html [--spec SPEC]``."""
    from app.export import gltf, viewer

    output = _file_to_write(args.output)
    three = viewer.find_three()  # before any work: a missing three.js is the user's set-up, not their snippet
    snippet, spec = gltf.load_posed(args.snippet, args.spec)
    from app.animation import animate  # scipy: once the input is known good
    page = viewer.render_html(snippet, spec, animate(snippet, spec), three=three)
    atomic_write_text(output, page)
    print(f"wrote {output} ({len(page.encode('utf-8')) / 1e6:.1f} MB: {len(snippet.instance_ids)} instances, "
          f"{len(snippet.keyframes)} keyframes; open it in a browser, no network needed)")
    return 0


def train(args) -> int:
    """``snippet train``."""
    from generator.errors import DatasetError

    _file_to_write(args.out)  # before the data is read: a place that takes the checkpoint
    # the data file's own checks (generator.dataset.read_dataset's first), before torch is imported
    guard.regular_file(args.data, DatasetError, folder="is a folder, not a dataset file", limit=guard.MAX_DATA_BYTES)
    from generator import training  # torch: only the generator's commands load the generator

    options = training.TrainingOptions(epochs=args.epochs, batch=args.batch, learning_rate=args.lr,
                                       patience=args.patience, seed=args.seed, hidden=args.hidden, rounds=args.rounds,
                                       temporal=not args.no_temporal, rules=not args.no_rules)
    if not args.lr > 0:
        raise UserError(f"--lr must be positive, got {args.lr}")
    try:
        training.torch_device(args.device)  # before the data is read
    except UserError as error:
        raise UserError(f"--device {args.device}: {error}") from None
    command = ["snippet", *getattr(args, "argv", ["train"])]
    record = training.train(args.data, args.out, options, resume=args.resume, device=args.device, command=command,
                   progress=not args.quiet)
    print(f"wrote {args.out}: best validation NLL {record['best_validation_nll']:.3f} nats/transition at epoch "
          f"{record['best_epoch']} of {record['epochs_done']} ({record['stop_reason']}), "
          f"{record['seconds']:.0f} s")
    return 0


def evaluate(args) -> int:
    """``snippet eval``: load the data and the models, evaluate, print the table (and write ``--json``)."""
    from generator.dataset import read_dataset

    if args.json and Path(args.json).is_dir():
        raise UserError(f"{args.json}: is a folder; give a file name for the JSON report")
    if args.json:
        _file_to_write(args.json)
    specs = [load_spec(path) for path in args.spec or ()]  # a mistake in a spec, before the data is read
    sequences = read_dataset(args.data)
    if not sequences:
        raise UserError(f"{args.data}: the dataset holds no sequences")
    given = [(option, path, name) for option, path, name in (("--model", args.model, "model"),
                                                              ("--ablation", args.ablation, "no temporal"))
             if path is not None]
    for option, path, _ in given:
        if not Path(path).is_file():
            raise UserError(f"{path}: no such model file ({option})")
    # torch: only the generator's commands load the generator, once their inputs are known to be there
    from generator import evaluate as evaluation
    from generator.checkpoint import load_model

    models = {name: load_model(path) for _, path, name in given}
    for name in list(models):  # each generator sampled alone (no sampling rule) and with the sampler's rules
        models[f"{name} alone"] = models[name].alone()
        models[f"{name} + rules"] = models.pop(name)
    for name, model in models.items():
        if not set(model.labels) & {s.snippet.label for s in sequences}:
            raise UserError(f"the {name} knows the labels {', '.join(model.labels)}; {args.data} has none of them")
    learnt = {model.vocabulary.venue_of(label) for model in models.values() for label in model.labels}
    for spec in specs:  # the venue names in the checkpoints, matched to the specs given
        if models and spec.venue not in learnt:
            raise UserError(f"{spec.path}: the spec is of venue {spec.venue!r}, but the model learnt its "
                            f"activities in {', '.join(repr(v) for v in sorted(learnt))}")
    try:
        report = evaluation.evaluate(models, sequences, samples=args.samples, seed=args.seed,
                                     max_keyframes=args.max_keyframes, specs=specs)
    except UserError as error:
        raise UserError(f"{args.data}: {error}") from None
    report["data"] = str(args.data)
    report["models"] = {"model": args.model, "ablation": args.ablation}
    if args.json:
        atomic_write_text(args.json, json.dumps(evaluation.json_safe(report), indent=2, allow_nan=False) + "\n")
    print(evaluation.format_report(report, str(args.data)))
    return 0


def data_stats(args) -> int:
    """``snippet data stats FILE [--json]``."""
    # the generator's data packages load with the commands that use them, as the generator itself (torch)
    from generator.data import stats as dataset_stats
    from generator.dataset import read_dataset

    specs = [load_spec(path) for path in args.spec or ()]  # a mistake in a spec, before the data is read
    check = (lambda line: dataset_stats.spec_problem(line, specs)) if specs else None
    stats = dataset_stats.dataset_stats(read_dataset(args.file, check))
    if args.json:
        print(json.dumps({"file": args.file, **({"specs": [s.path for s in specs]} if specs else {}), **stats},
                         indent=2))
    else:
        print(dataset_stats.format_stats(args.file, stats))
        if specs:
            print(f"\nevery node, edge and status category is in {', '.join(shown_path(s.path) for s in specs)}")
    return 0


def data_overcooked(args) -> int:
    """``snippet data overcooked -o FILE [--trials DIR] [--seed N]``."""
    # the generator's data packages load with the commands that use them, as the generator itself (torch)
    from generator.data import overcooked
    from generator.dataset import write_dataset

    _file_to_write(args.output)
    sequences = overcooked.convert(args.trials, seed=args.seed)
    count = write_dataset(args.output, sequences)
    frames = sum(len(s.snippet.keyframes) for s in sequences)
    by_split = {split: sum(s.split == split for s in sequences) for split in ("train", "validation", "test")}
    print(f"wrote {args.output}: {count} sequences, {frames} keyframes "
          f"({', '.join(f'{n} {s}' for s, n in by_split.items())})")
    return 0


def data_synthetic(args) -> int:
    """``snippet data synthetic --venue V -o FILE [--sequences N] [--seed N]``."""
    # the generator's data packages load with the commands that use them, as the generator itself (torch)
    from generator.data import synthetic
    from generator.dataset import SPLITS, write_dataset

    _file_to_write(args.output)
    try:
        synthetic.venues(args.venue)
    except UserError as error:
        raise UserError(f"--venue: {error}") from None
    sequences = synthetic.simulate(args.venue, args.sequences or synthetic.DEFAULT_SEQUENCES, args.seed)
    count = write_dataset(args.output, sequences)
    keyframes = sum(len(s.snippet.keyframes) for s in sequences)
    labels = sorted({s.snippet.label for s in sequences})
    splits = ", ".join(f"{sum(s.split == split for s in sequences)} {split}" for split in SPLITS)
    print(f"wrote {args.output}: {count} sequences, {keyframes} keyframes, "
          f"{len(labels)} label{'s' * (len(labels) != 1)} ({', '.join(labels)}; {splits})")
    return 0


def data_moma(args) -> int:
    """``snippet data moma ANNOTATIONS.json -o FILE [--seed N]``."""
    # the generator's data packages load with the commands that use them, as the generator itself (torch)
    from generator.data import moma
    from generator.dataset import SPLITS, write_dataset
    from generator.errors import SourceError

    _file_to_write(args.output)
    sub_activities = moma.load_annotations(args.annotations)
    sequences = moma.convert(sub_activities, seed=args.seed)
    if not sequences:
        raise SourceError(f"{args.annotations}: no sub-activity has an annotated interaction; nothing to write")
    count = write_dataset(args.output, sequences)
    keyframes = sum(len(s.snippet.keyframes) for s in sequences)
    skipped = len(sub_activities) - count
    note = f"; {skipped} {'sub-activity' if skipped == 1 else 'sub-activities'} without interactions skipped" \
        if skipped else ""
    labels = len({s.snippet.label for s in sequences})
    splits = ", ".join(f"{sum(s.split == split for s in sequences)} {split}" for split in SPLITS)
    print(f"wrote {args.output}: {count} sequences, {keyframes} keyframes, "
          f"{labels} label{'s' * (labels != 1)} ({splits}){note}")
    return 0


def generate(args) -> int:
    """``snippet generate --activity LABEL -o FILE [--model M] [--seed N] [--temperature T] [--init PARTIAL]
    [--spec SPEC]``: with ``--spec``, the first sample that venue spec accepts (:func:`app.run.draw_accepted`)."""
    from generator.header import check_model_file, shipped_model_for

    _file_to_write(args.output)
    spec = load_spec(args.spec) if args.spec else None  # a mistake in the spec, before the model is read
    if args.model:
        check_model_file(args.model)  # before torch is imported
    else:
        shipped_model_for(args.activity)  # an unknown activity, from the files' headers: before torch is imported
    # the generator's model, read and sampled with numpy (generator.weights, generator.inference): no torch
    from generator.checkpoint import default_model_for, load_model
    from generator.errors import GenerationError
    from generator.sampling import Sampler

    model = load_model(args.model) if args.model else default_model_for(args.activity)
    venue = model.vocabulary.venue_of(args.activity) if args.activity in model.labels else None
    if spec is not None and venue is not None:
        from app.run import match_venue

        match_venue(spec, venue, f"the model learnt {args.activity!r} in")
    init = None
    if args.init:
        partial = read_snippet(args.init)
        if len(partial.keyframes) != 1:
            raise GenerationError(f"{args.init}: a partial graph is one keyframe, this file has "
                                  f"{len(partial.keyframes)}")
        init = partial.keyframes[0]
    started = time.perf_counter()
    sampler = Sampler(model.inference, args.activity, args.seed, args.temperature)
    rejected: tuple[str, ...] = ()
    try:
        if spec is None:
            result = sampler.sample(args.max_keyframes, init)
        else:
            from app.run import MAX_DRAWS, AllRefused, draw_accepted, spec_accepts

            try:
                result, _, rejected = draw_accepted(lambda: sampler.sample(args.max_keyframes, init),
                                                    lambda sample: spec_accepts(spec, sample.keyframes))
            except AllRefused as refused:
                raise UserError(f"none of {MAX_DRAWS} samples of {args.activity!r} fits {spec.path}; the first: "
                                f"{refused.reasons[0]}") from None
    except GenerationError as error:
        raise GenerationError(f"{args.init}: {error}" if args.init and not str(error).startswith(args.init)
                              else str(error)) from None
    seconds = time.perf_counter() - started
    venue = model.vocabulary.venue_of(args.activity)
    snippet = Snippet(args.activity, venue, tuple(result.keyframes), source=f"generated by {model.name}")
    write_snippet(snippet, args.output)
    nodes = len(snippet.instance_ids)
    checked = ""
    if spec is not None:
        checked = f"; {shown_path(spec.path)} accepts it" + (
            f" ({len(rejected)} earlier draw{'s' * (len(rejected) != 1)} broke its rules)" if rejected else "")
    print(f"wrote {args.output}: {len(result.keyframes)} keyframes, {nodes} instances, venue {venue!r} "
          f"({'the model ended it' if result.stopped == 'terminated' else 'stopped at --max-keyframes'}; "
          f"model {model.name}, seed {args.seed}, {seconds * 1000:.0f} ms{checked})")
    return 0


def compile_spec(args) -> int:
    """``snippet compile SPEC [--json] [--keyframes FILE]``."""
    compiled = None
    if args.keyframes:
        spec, _, compiled = _load_for(args.spec, args.keyframes)
    else:
        spec = load_spec(args.spec)
    templates = describe_templates(spec)
    if args.json:
        out = {"spec": spec.path, "venue": spec.venue, "categories": describe_categories(spec),
               "templates": templates, "rules": describe_rules(spec)}
        if compiled is not None:
            out["instances"] = [_instance_row(c) for c in compiled.constraints]
            out["attachments"] = [vars(a) for a in compiled.attachments]
        print(json.dumps(out, indent=2))
        return 0
    print(f"venue {spec.venue!r} ({spec.path}): {len(spec.categories)} node categories, "
          f"{sum(not e.is_self for e in spec.edges.values())} interaction and "
          f"{sum(e.is_self for e in spec.edges.values())} status categories, {len(spec.templates)} templates")
    print()
    rows = [[r["edge"], r["template"], r["kind"] + (" (at least)" if r["at least"] else "")
             + (" (aux)" if r["auxiliary"] else ""), _num(r["D"]),
             _num(r["lambda"]), _num(r["weight"]), _tolerance(r), r["distance"] or r["suitability"], r["conditions"]]
            for r in templates]
    print(format_table(["edge category", "template", "kind", "D", "λ", "weight", "met within",
                        "distance d(u,v) / suitability s(u,v)", "conditions"], rows))
    rules = describe_rules(spec)

    def scope(rule):
        return f" (edges: {', '.join(rule['edges'])})" if rule["edges"] else ""

    lines = [f"  side: {r['side']} of v when {r['when']}{scope(r)}" for r in rules["sides"]]
    if "outline" in rules:  # a room of its own outline: its corners, the floor the instances keep to
        lines.insert(0, "  room: the outline " + ", ".join(f"({x:g}, {y:g})" for x, y in rules["outline"]))
    lines += [f"  region: v.{r['point']} when {r['when']}{scope(r)}" for r in rules["regions"]]
    lines += [f"  surface: on {', '.join(r['on'])}" + (f" (their tops {', '.join(r['tops'])})" if r.get("tops") else "")
              + f" when {r['when']}" for r in rules["surfaces"]]
    lines += [f"  implicit {r['name']!r}: add {r['add']!r} when {r['when']}"
              + (f" (via {r['via']!r})" if r.get("via") else "") for r in rules["implicit"]]
    lines += [f"  description {r['name']!r}{' (default)' if r['default'] else ''}: {r['rule']}"
              + (f", except {', '.join(r['except'])}" if r.get("except") else "") for r in rules["descriptions"]]
    if lines:
        print("\nrules:")
        print("\n".join(lines))
    if compiled is not None:
        print(f"\n{args.keyframes}: {compiled.n_frames} keyframes, {len(compiled.instances)} instances, "
              f"{len(compiled.constraints)} constraints in {len(compiled.groups)} groups, "
              f"{len(compiled.attachments)} attachments")
        rows = [[str(c.frame), c.u, c.v, c.edge, c.template, c.kind, c.implicit or ""]
                for c in sorted(compiled.constraints, key=lambda c: (c.frame, c.u, c.v, c.edge, c.template))]
        print(format_table(["frame", "u", "v", "edge", "template", "kind", "implicit rule"], rows))
        if compiled.attachments:
            rows = [[str(a.frame), a.child, a.parent, a.edge, a.anchor + (" (free)" if a.free else "")]
                    for a in compiled.attachments]
            print()
            print(format_table(["frame", "child", "parent", "edge", "anchor"], rows))
    return 0


def _load_for(spec_path: str, keyframes_path: str):
    # the constraint compiler (and through it numpy's linear algebra): only for the commands that compile keyframes
    from constraints.compiler import check_descriptions, compile_constraints
    from constraints.errors import CompileError

    spec = load_spec(spec_path)
    snippet = read_snippet(keyframes_path)
    if snippet.venue != spec.venue:
        raise UserError(f"{keyframes_path}: $.venue: the keyframes are for venue {snippet.venue!r}, "
                        f"the spec is for {spec.venue!r}")
    try:
        compiled = compile_constraints(spec, snippet.keyframes)
        check_descriptions(spec, snippet.keyframes)
    except CompileError as error:  # an edge is named by its place as written in the file
        where = edge_place(read_json(keyframes_path), *error.edge) if error.edge else None
        raise UserError(f"{keyframes_path}: {where or error.where}: {error.message}") from None
    except UserError as error:
        raise UserError(f"{keyframes_path}: {error}") from None
    if len(compiled.constraints) > MAX_CONSTRAINTS:  # README, "Limits": refused before the solver starts
        raise UserError(f"{keyframes_path}: {len(compiled.constraints)} constraint instances; at most "
                        f"{MAX_CONSTRAINTS} are solved (split the keyframes into several files)")
    return spec, snippet, compiled


def instantiate(args) -> int:
    """``snippet instantiate KEYFRAMES --spec SPEC -o OUT [--backend B] [--stages S] [--seed N] ...``."""
    from solver import pipeline
    from solver.backends import get_backend

    get_backend(args.backend)  # an unknown name fails before any work
    for output in (args.output, args.report):
        if output:
            _file_to_write(output)
    spec, snippet, compiled = _load_for(args.spec, args.keyframes)
    # what checks (shapely, scipy): once the inputs are known good
    from app.check import check_snippet, format_verdict
    from app.run import SUMMARY_FAILURES

    iterations = args.iterations or (pipeline.DEFAULT_ITERATIONS if args.backend == "anneal" else 100)
    bar = None if args.quiet else ProgressBar(iterations, f"instantiating ({args.backend})")
    offset = {"2d": 0}

    def on_progress(p):
        if bar is not None:
            done = p.iteration + (offset["2d"] if p.stage == "3d" else 0)
            if p.stage == "2d":
                offset["2d"] = p.iteration
            bar.update(done, f"{p.stage} best {p.best:.3f}")

    result = pipeline.instantiate(compiled, backend=args.backend, stages=args.stages, seed=args.seed,
                                  iterations=iterations, callback=on_progress, label=snippet.label,
                                  source=snippet.source)
    if bar is not None:
        bar.close()
    verdict = check_snippet(result.snippet, spec)
    write_snippet(result.snippet, args.output)
    if args.report:
        atomic_write_text(args.report, dumps({**report_dict(result), "plausibility": verdict.to_dict()}))
    print(summary(result, args.output))
    print(format_verdict(verdict, limit=SUMMARY_FAILURES))
    return 0


def check(args) -> int:
    """``snippet check OUT/ | SNIPPET.json [--spec SPEC] [--json] [--keyframes-only] [--tolerance M]``: the
    independent verdict; exit 0 when it passes, 1 when it finds failures (2 for bad input, as everywhere)."""
    from app.export import gltf

    path = Path(args.snippet)
    spec_path = args.spec
    if path.is_dir():
        folder, path = path, path / "snippet.json"
        if not path.is_file():
            raise UserError(f"{args.snippet}: no snippet.json in this folder (give a run's output folder or an "
                            "instantiated snippet file)")
        if spec_path is None:
            spec_path = _recorded_spec(folder)
    if not args.tolerance >= 0:
        raise UserError(f"--tolerance must be 0 or more metres, got {args.tolerance}")
    snippet, spec = gltf.load_posed(str(path), spec_path)
    from app.check import check_snippet, format_verdict  # shapely, scipy: once the input is known good

    verdict = check_snippet(snippet, spec, tolerance=args.tolerance, walks=not args.keyframes_only)
    if args.json:
        print(json.dumps({"snippet": str(path), "spec": shown_path(spec.path), **verdict.to_dict()}, indent=2))
    else:
        print(f"{path}: {format_verdict(verdict, limit=args.limit)}")
    return 0 if verdict.passed else 1


def _recorded_spec(folder: Path) -> str | None:
    """The spec a run's folder was made with, as its report.json records it (``snippet run --spec``), when that
    file is still there unchanged (its SHA-256); else None, and the venue's shipped spec judges."""
    report = folder / "report.json"
    if not report.is_file():
        return None
    try:
        recorded = guard.read_json(report, UserError).get("spec", {})
        name, digest = recorded.get("file"), recorded.get("sha256")
        if not isinstance(name, str) or not Path(name).is_file():
            return None
        if hashlib.sha256(guard.read_bytes(name, UserError)).hexdigest() != digest:
            return None
    except (UserError, AttributeError):
        return None
    return name


def report_dict(result) -> dict:
    """The per-constraint report as plain data (deterministic: no timings)."""
    return {
        "backend": result.backend, "stages": result.n_stages, "seed": result.seed,
        "satisfied": result.satisfied, "total": result.total, "collisions": len(result.collisions),
        "cost": round(result.fun, 9), "iterations": result.nit, "evaluations": result.nfev,
        "stop_reason": result.stop_reason,
        "constraints": [{**_instance_row(r.constraint), "cost": round(r.cost, 9), "satisfied": r.satisfied}
                        for r in result.report],
        "collision_pairs": [{"frame": c.frame, "a": c.a, "b": c.b, "depth": round(c.depth, 6)}
                            for c in result.collisions],
        "supports": result.supports,
    }


def summary(result, output: str) -> str:
    lines = [f"wrote {output}",
             f"constraints satisfied: {result.satisfied}/{result.total}"
             f" ({result.satisfied / max(result.total, 1):.1%})",
             f"collisions (the solver's colliders): {len(result.collisions)}",
             f"final cost: {result.fun:.4f}",
             f"time: {result.seconds:.2f} s ({result.nit} iterations, {result.nfev} evaluations, "
             f"stopped: {result.stop_reason})"]
    if result.unmet:
        lines.append("unmet constraints:")
        rows = [[str(r.constraint.frame), r.constraint.edge, f"{r.constraint.u} -> {r.constraint.v}",
                 r.constraint.template + (f" (implicit: {r.constraint.implicit})" if r.constraint.implicit else ""),
                 f"{r.cost:.3f}"] for r in sorted(result.unmet, key=lambda r: (r.constraint.frame, r.constraint.edge))]
        lines.append(format_table(["keyframe", "edge", "pair", "template", "cost"], rows))
    for c in result.collisions:
        lines.append(f"collision in keyframe {c.frame}: {c.a} and {c.b} overlap by {c.depth * 100:.1f} cm")
    return "\n".join(lines)


def _instance_row(c) -> dict:
    return {"frame": c.frame, "u": c.u, "v": c.v, "edge": c.edge, "template": c.template, "kind": c.kind,
            "implicit": c.implicit}


def _tolerance(row: dict) -> str:
    """A template's tolerance as the compile table shows it: ``0.01 m``, ``15°``."""
    if row["tolerance"] is None:
        return ""
    return f"{row['tolerance']:g}°" if row["tolerance unit"] == "degrees" else f"{row['tolerance']:.3g} m"


def _num(x) -> str:
    if x is None:
        return ""
    return f"{x:g}" if isinstance(x, float | int) else str(x)
