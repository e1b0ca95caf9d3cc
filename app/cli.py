"""The ``snippet`` command line: the parser and ``main``. Each command's work is an adapter in :mod:`app.commands`;
every user mistake ends in one message on stderr and exit code 2."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from snippet.errors import UserError

EXIT_USAGE = 2
EXIT_BUG = 70  # EX_SOFTWARE: an internal error, not the user's
REPORT_TO = "the project's issue tracker (README, \"Reporting a bug\")"
# Bounds of the numeric options (README, "Limits"): each keeps a command's work and memory within reach.
MAX_SEED = 2**32 - 1
MAX_ITERATIONS = 10_000_000
MAX_KEYFRAMES = 200  # snippet.io.MAX_KEYFRAMES: the most a keyframe file may hold
MAX_HIDDEN = 1024  # generator.model.MAX_HIDDEN: a checkpoint's config is held to the same bounds
MAX_ROUNDS = 16  # generator.model.MAX_ROUNDS
MIN_TEMPERATURE, MAX_TEMPERATURE = 0.01, 100.0
FORMATS_HELP = ("the files to make, comma-separated: keyframes, snippet, pictures, gif, html, glb, bvh (a BVH file "
                "per character), usd (snippet.usda), or 'dataset' (keyframes and snippet: nothing drawn), 'default' "
                "(all but bvh and usd: the default) or 'all'; report.json is always written")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: same shape as ours, exit code 2
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _venue_or_spec(command: argparse.ArgumentParser) -> None:
    """``--venue`` (a shipped venue) or ``--spec`` (the user's own), for the commands that run a model's activity."""
    where = command.add_mutually_exclusive_group()
    where.add_argument("--venue", help="shipped venue whose spec instantiates it (default: the venue the model "
                       "learnt the activity in)")
    where.add_argument("--spec", metavar="SPEC.yaml", help="your own venue spec; its venue: must be the one the "
                       "model learnt the activity in")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="snippet", description="Generate and instantiate activity snippets.")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    main_job = commands.add_parser("run", help="the main job: generate an activity, instantiate it in its venue and "
                                   "write keyframes, snippet, report, pictures, GIF, 3D page and glTF to a folder")
    main_job.add_argument("--activity", required=True, help='activity label, e.g. "serve food"')
    _venue_or_spec(main_job)
    main_job.add_argument("--seed", type=_seed, default=0, help="random seed of generation and instantiation "
                          "(default 0); same seed, same files")
    main_job.add_argument("--model", help="generator checkpoint (default: the shipped model that knows the activity)")
    main_job.add_argument("--iterations", type=_at_least(2, MAX_ITERATIONS), default=None,
                          help="the solver's iteration budget over both stages (default: the solver's default)")
    main_job.add_argument("--max-keyframes", type=_at_least(1, MAX_KEYFRAMES), default=20,
                          help="most keyframes (default 20)")
    main_job.add_argument("--scene", metavar="ROOM.json",
                          help="a real scene (section 7.4): measured instances and relations that stay as they are; "
                               "the generator adds virtual ones around them")
    main_job.add_argument("--formats", default="default", help=FORMATS_HELP)
    main_job.add_argument("-o", "--output", required=True, help="folder to write (made whole or not at all)")
    main_job.add_argument("--force", action="store_true", help="replace the output folder if it exists")
    main_job.add_argument("--quiet", action="store_true", help="no progress display on stderr")
    main_job.set_defaults(run=_command("run_main"))

    batch = commands.add_parser("batch", help="many snippets of one activity, one folder per seed, each the files "
                                "`snippet run --seed S` writes; local processes, or a Ray cluster; resumable")
    batch.add_argument("--activity", required=True, help='activity label, e.g. "serve food"')
    _venue_or_spec(batch)
    which = batch.add_mutually_exclusive_group(required=True)
    which.add_argument("--count", type=_at_least(1, MAX_SEED + 1), help="seeds 0 to N-1")
    which.add_argument("--seeds", metavar="A:B", help="seeds A to B-1")
    batch.add_argument("--model", help="generator checkpoint (default: the shipped model that knows the activity)")
    batch.add_argument("--iterations", type=_at_least(2, MAX_ITERATIONS), default=None,
                       help="the solver's iteration budget over both stages (default: the solver's default)")
    batch.add_argument("--max-keyframes", type=_at_least(1, MAX_KEYFRAMES), default=20,
                       help="most keyframes (default 20)")
    batch.add_argument("--scene", metavar="ROOM.json", help="a real scene (section 7.4) every snippet keeps")
    batch.add_argument("--formats", default="dataset", help=FORMATS_HELP.replace(": the default", "")
                       + " (default: dataset)")
    batch.add_argument("--workers", type=_at_least(1, 1024), default=None,
                       help="worker processes (default: the cores of this machine; with --ray ADDRESS: the "
                            "cluster's CPUs)")
    batch.add_argument("--ray", metavar="auto|ADDRESS", help="run on Ray: 'auto' starts a local Ray, an address "
                       "joins that cluster (pip install 'activity-snippets[ray]')")
    batch.add_argument("--nice", type=_at_least(0, 19), default=None,
                       help="the workers' niceness (default: this process's)")
    batch.add_argument("-o", "--output", required=True, help="the batch's folder; run again to resume it")
    batch.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    batch.set_defaults(run=_command("batch"))

    play = commands.add_parser("play", help="play an activity (section 7.3): a local page where you move one "
                               "character with the keyboard and pick its actions; the rest of the scene answers")
    play.add_argument("--activity", required=True, help='activity label, e.g. "cook onion soup"')
    where = play.add_mutually_exclusive_group()
    where.add_argument("--venue", help="shipped venue to play in (default: the venue the model learnt the activity in)")
    where.add_argument("--spec", metavar="SPEC.yaml", help="your own venue spec to play in; its venue: must be the one "
                       "the model learnt the activity in")
    play.add_argument("--model", help="generator checkpoint (default: the shipped model that knows the activity)")
    play.add_argument("--scene", metavar="ROOM.json",
                      help="a real scene (section 7.4) to start from: its instances stay where they were measured")
    play.add_argument("--seed", type=_seed, default=0, help="random seed (default 0); same seed and actions, same game")
    play.add_argument("--player", metavar="ID", help="the character you play, an id of the first keyframe (default: "
                      "its first virtual character); an unknown id lists the characters")
    play.add_argument("--port", type=_port, default=0,
                      help="port on 127.0.0.1 to serve the page on (default 0: a free one, printed)")
    play.set_defaults(run=_command("play"))

    compile_ = commands.add_parser("compile", help="check a venue spec and print its constraint table")
    compile_.add_argument("spec", help="venue spec (YAML)")
    compile_.add_argument("--json", action="store_true", help="print JSON instead of a table")
    compile_.add_argument("--keyframes", metavar="FILE",
                          help="also list the constraint instances this keyframe file yields")
    compile_.set_defaults(run=_command("compile_spec"))

    inst = commands.add_parser("instantiate", help="place and pose the instances of a keyframe file (section 6.2)")
    inst.add_argument("keyframes", help="keyframe description file (JSON)")
    inst.add_argument("--spec", required=True, help="venue spec (YAML)")
    inst.add_argument("-o", "--output", required=True, help="snippet file to write (JSON, with poses)")
    inst.add_argument("--backend", default="anneal", help="anneal (default), basinhopping or dual_annealing")
    inst.add_argument("--stages", type=int, choices=(1, 2), default=2,
                      help="2: coarse 2D then fine 3D (default); 1: straight to 3D (the Fig. 9 ablation)")
    inst.add_argument("--seed", type=_seed, default=0, help="random seed (default 0); same seed, same output")
    inst.add_argument("--iterations", type=_at_least(2, MAX_ITERATIONS), default=None,
                      help="iteration budget over both stages (anneal default 2000)")
    inst.add_argument("--report", metavar="FILE", help="also write the per-constraint report (JSON)")
    inst.add_argument("--quiet", action="store_true", help="no progress display")
    inst.set_defaults(run=_command("instantiate"))

    check = commands.add_parser("check", help="the independent verdict on an instantiated snippet: collisions, "
                                "support, anchors, room, description rules, walks (exit 1 when something fails)")
    check.add_argument("snippet", help="a run's output folder (its snippet.json) or an instantiated snippet file")
    check.add_argument("--spec", help="venue spec (YAML; default: the shipped spec of the snippet's venue)")
    check.add_argument("--json", action="store_true", help="print the verdict as JSON")
    check.add_argument("--keyframes-only", action="store_true", help="check the keyframes, not the walks between")
    check.add_argument("--tolerance", type=_number(0, 10, "metres"), default=0.01,
                       help="metres a measure may be off before it fails (default 0.01)")
    check.add_argument("--limit", type=_at_least(1, 100_000), default=20,
                       help="failures listed, worst first (default 20)")
    check.set_defaults(run=_command("check"))

    data = commands.add_parser("data", help="training datasets: convert, simulate, inspect")
    sources = data.add_subparsers(dest="source", required=True, parser_class=_Parser)
    stats = sources.add_parser("stats", help="counts per label, category, keyframes and edits of a dataset")
    stats.add_argument("file", help="dataset (JSON Lines)")
    stats.add_argument("--json", action="store_true", help="print JSON instead of tables")
    stats.add_argument("--spec", metavar="SPEC.yaml", action="append",
                       help="check every sequence against this venue spec: a node, edge or status category it lacks "
                            "is refused with its line (repeat for a dataset of several venues)")
    stats.set_defaults(run=_command("data_stats"))
    overcooked = sources.add_parser("overcooked", help="real human-human Overcooked play (overcooked-ai 1.1.0)")
    overcooked.add_argument("-o", "--output", required=True, help="dataset to write (JSON Lines)")
    overcooked.add_argument("--trials", metavar="DIR", help="folder with clean_{train,test}_trials.pickle "
                            "(default: the installed overcooked-ai package's human_data)")
    overcooked.add_argument("--seed", type=_seed, default=0, help="seed of the train/validation split")
    overcooked.set_defaults(run=_command("data_overcooked"))
    moma = sources.add_parser("moma", help="MOMA / MOMA-LRG annotations")
    moma.add_argument("annotations", help="the annotation file (JSON)")
    moma.add_argument("-o", "--output", required=True, help="dataset to write (JSON Lines)")
    moma.add_argument("--seed", type=_seed, default=0, help="seed of the split")
    moma.set_defaults(run=_command("data_moma"))
    synthetic = sources.add_parser("synthetic", help="simulated venue activities (rule-based, seeded)")
    synthetic.add_argument("--venue", required=True, help="venue to simulate (restaurant, reception, ...)")
    synthetic.add_argument("-o", "--output", required=True, help="dataset to write (JSON Lines)")
    synthetic.add_argument("--sequences", type=_at_least(1, 100_000), default=None, help="sequences per label")
    synthetic.add_argument("--seed", type=_seed, default=0, help="random seed")
    synthetic.set_defaults(run=_command("data_synthetic"))

    train = commands.add_parser("train", help="train a keyframe description generator on a dataset (section 5)")
    train.add_argument("--data", required=True, help="dataset (JSON Lines) with train and validation splits")
    train.add_argument("--out", required=True, help="checkpoint to write (rewritten after every epoch)")
    train.add_argument("--epochs", type=_at_least(1, 100_000), default=30, help="most epochs (default 30)")
    train.add_argument("--batch", type=_at_least(1, 4096), default=8, help="sequences per step (default 8)")
    train.add_argument("--lr", type=_number(0, 1, "", low_open=True), default=2e-3,
                       help="Adam learning rate (default 0.002)")
    train.add_argument("--patience", type=_at_least(1, 100_000), default=4,
                       help="epochs without a better validation NLL before stopping (default 4)")
    train.add_argument("--hidden", type=_at_least(1, MAX_HIDDEN), default=64, help="width of every state (default 64)")
    train.add_argument("--rounds", type=_at_least(1, MAX_ROUNDS), default=3,
                       help="message passing rounds T (default 3)")
    train.add_argument("--no-temporal", action="store_true",
                       help="the ablation without the temporal module (Eq. 5): no memory of earlier keyframes")
    train.add_argument("--no-rules", action="store_true",
                       help="train without the venue spec's rules as masks (by default the model gives probability "
                            "zero to what the spec forbids, in training and sampling alike)")
    train.add_argument("--seed", type=_seed, default=0, help="random seed (default 0)")
    train.add_argument("--resume", action="store_true", help="continue the unfinished training in --out")
    train.add_argument("--device", default="cpu", help="torch device (default cpu; e.g. cuda)")
    train.add_argument("--quiet", action="store_true", help="no progress display")
    train.set_defaults(run=_command("train"))

    generate = commands.add_parser("generate", help="sample a keyframe description sequence for an activity")
    generate.add_argument("--activity", required=True, help='activity label, e.g. "serve food"')
    generate.add_argument("--model", help="checkpoint (default: the shipped model that knows the activity)")
    generate.add_argument("-o", "--output", required=True, help="keyframe description file to write (JSON)")
    generate.add_argument("--seed", type=_seed, default=0, help="random seed (default 0); same seed, same output")
    generate.add_argument("--temperature", type=_number(MIN_TEMPERATURE, MAX_TEMPERATURE, ""), default=1.0,
                          help="sampling temperature (default 1)")
    generate.add_argument("--max-keyframes", type=_at_least(1, MAX_KEYFRAMES), default=20,
                          help="most keyframes (default 20)")
    generate.add_argument("--init", metavar="PARTIAL.json",
                          help="a partial keyframe description to complete; its fixed nodes and edges are kept")
    generate.add_argument("--spec", metavar="SPEC.yaml",
                          help="write only keyframes this venue spec accepts (drawn again, as snippet run does, up "
                               "to 10 times); its venue: must be the one the model learnt the activity in")
    generate.set_defaults(run=_command("generate"))

    export = commands.add_parser("export", help="an instantiated snippet as glTF 2.0 binary (.glb), BVH (one file per "
                                 "character) or USD (UsdSkel) for 3D tools, engines and motion-capture tools")
    export.add_argument("snippet", help="instantiated snippet file (JSON, with poses)")
    export.add_argument("-o", "--output", required=True, help="file to write (.glb; .usda, .usdc or .usd), or for bvh "
                        "the folder to write (one <character>.bvh each)")
    export.add_argument("--format", choices=("glb", "bvh", "usd"), default="glb",
                        help="glb (default): glTF 2.0 binary; bvh: y-up, centimetres; usd: UsdSkel, z-up, metres")
    export.add_argument("--force", action="store_true", help="bvh: replace the output folder if it exists")
    export.add_argument("--spec", help="venue spec (YAML; default: the shipped spec of the snippet's venue)")
    export.add_argument("--keyframes-only", action="store_true",
                        help="animate only the keyframe poses (default: the interpolated animation, walks included)")
    export.set_defaults(run=_command("export"))

    view = commands.add_parser("view", help="an instantiated snippet as one self-contained HTML page (3D, timeline)")
    view.add_argument("snippet", help="instantiated snippet file (JSON, with poses)")
    view.add_argument("-o", "--output", required=True, help="file to write (.html)")
    view.add_argument("--spec", help="venue spec (YAML; default: the shipped spec of the snippet's venue)")
    view.set_defaults(run=_command("view"))

    render = commands.add_parser("render", help="keyframe pictures (PNG, as the paper's Fig. 3 / 8) and a GIF "
                                 "of an instantiated snippet")
    render.add_argument("snippet", help="instantiated snippet file (JSON, with poses)")
    render.add_argument("-o", "--output", required=True,
                        help="folder to write: keyframes.png, keyframe-NN.png, snippet.gif")
    render.add_argument("--spec", help="venue spec (YAML; default: the shipped spec of the snippet's venue)")
    render.add_argument("--force", action="store_true", help="replace the output folder if it exists")
    render.add_argument("--no-gif", action="store_true", help="keyframe pictures only")
    render.set_defaults(run=_render)

    evaluation = commands.add_parser("eval", help="the generator against its baselines on a test split (NLL, "
                                     "distance, novelty, validity, causality, labels)")
    evaluation.add_argument("--model", help="generator checkpoint (without it: the Markov baseline alone)")
    evaluation.add_argument("--data", required=True, help="dataset (JSON Lines) with train and test splits")
    evaluation.add_argument("--ablation", metavar="MODEL_NO_TEMPORAL",
                            help="also a checkpoint trained without the temporal module")
    evaluation.add_argument("--samples", type=_at_least(1, 10_000), default=20,
                            help="generated sequences per label (default 20)")
    evaluation.add_argument("--max-keyframes", type=_at_least(1, MAX_KEYFRAMES), default=20,
                            help="longest generated sequence (default 20)")
    evaluation.add_argument("--seed", type=_seed, default=0, help="random seed (default 0); same seed, same output")
    evaluation.add_argument("--spec", metavar="SPEC.yaml", action="append",
                            help="the venue spec that judges validity and causality for its venue (default: the "
                                 "shipped spec of each venue; repeat for several venues)")
    evaluation.add_argument("--json", metavar="OUT", help="also write the report as JSON")
    evaluation.set_defaults(run=_command("evaluate"))
    return parser


def _command(name: str):
    """The adapter ``app.commands.<name>(args)`` of a command, imported only when the command runs: parsing
    the arguments (``--help``, a usage error) needs none of the packages behind it."""
    def run(args) -> int:
        from app import commands

        return getattr(commands, name)(args)
    return run


def _render(args) -> int:
    """``snippet render``: its snippet read (a missing or malformed file refused) before the adapter's module and
    the spec language it imports (a third of a second) are."""
    from snippet.io import read_snippet

    args.read = read_snippet(args.snippet)
    from app import commands

    return commands.render(args)


def _at_least(lowest: int, highest: int | None = None):
    """An argparse type: a whole number no smaller than ``lowest`` (and no larger than ``highest``)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < lowest:
            raise argparse.ArgumentTypeError(f"must be at least {lowest}, got {value}")
        if highest is not None and value > highest:
            raise argparse.ArgumentTypeError(f"must be at most {highest:,}, got {_short(value)}")
        return value
    return parse


def _seed(text: str) -> int:
    """An argparse type: a random seed, a whole number 0 to 2**32 - 1 (what every generator the project
    seeds accepts)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"a seed is 0 to {MAX_SEED} (2**32 - 1), got {_short(value)}")
    return value


def _number(lowest: float, highest: float, unit: str, *, low_open: bool = False):
    """An argparse type: a finite number from ``lowest`` (excluded with ``low_open``) to ``highest``."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        within = (lowest < value if low_open else lowest <= value) and value <= highest  # False for NaN
        if not within:
            low = f"above {lowest:g}" if low_open else f"at least {lowest:g}"
            raise argparse.ArgumentTypeError(f"must be {low} and at most {highest:g}{' ' + unit if unit else ''}, "
                                             f"got {text[:40]!r}")
        return value
    return parse


def _short(value: int) -> str:
    text = str(value)
    return text if len(text) <= 24 else f"{text[:12]}... ({len(text)} digits)"


def _port(text: str) -> int:
    """An argparse type: a TCP port, 0 to 65535 (0: any free one)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 0 to 65535, got {value}")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # recorded by commands that store how they were run
    try:
        return args.run(args) or 0
    except UserError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `snippet compile ... | head`
        return 0
    except Exception as error:  # noqa: BLE001 - what no check foresaw: a bug, said in one line, logged in full
        if os.environ.get("SNIPPET_TRACEBACK"):
            raise
        print(bug_report(error, args.argv), file=sys.stderr)
        return EXIT_BUG


def entry() -> None:
    """The ``snippet`` command (and ``python -m app``): :func:`main`, then out. After ``snippet run`` the process
    leaves at once (``os._exit``, once stdout and stderr are flushed): the interpreter's teardown of the modules a
    run imported (scipy, shapely, matplotlib) costs a fifth of a second of a run that is over, its folder written
    and its processes joined. Every other command, whose libraries may have work left at exit (Ray's cluster for a
    batch), ends as Python ends."""
    argv = sys.argv[1:]
    code = main(argv)
    if argv[:1] == ["run"]:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except OSError:  # a closed pipe: nothing more to say
            pass
        os._exit(code)
    sys.exit(code)


def bug_report(error: BaseException, argv: Sequence[str]) -> str:
    """Write ``error``'s traceback to a log file and return the one line that says it is a bug and where
    the log is. ``SNIPPET_TRACEBACK=1`` makes :func:`main` raise the error instead (the tests do)."""
    import datetime
    import tempfile
    import traceback

    text = (f"snippet {' '.join(argv)}\n{datetime.datetime.now().isoformat(timespec='seconds')}\n"
            f"python {sys.version.split()[0]}\n\n"
            + "".join(traceback.format_exception(type(error), error, error.__traceback__)))
    folder = Path(os.environ.get("SNIPPET_LOG_DIR") or Path(tempfile.gettempdir()) / "snippet-logs")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle = tempfile.NamedTemporaryFile("w", prefix="crash-", suffix=".log", dir=folder, delete=False,
                                             encoding="utf-8")
        with handle:
            handle.write(text)
        where = f"the traceback is in {handle.name}"
    except OSError as problem:
        where = f"the traceback could not be logged ({problem.strerror or problem})"
    summary = f"{type(error).__name__}: {str(error).splitlines()[0][:160]}" if str(error) else type(error).__name__
    return (f"error: a bug in snippet, not in your input ({summary}); {where}; please report it with that file "
            f"to {REPORT_TO}")


if __name__ == "__main__":
    entry()
