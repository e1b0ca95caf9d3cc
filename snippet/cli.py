"""The ``snippet`` command line. Every user mistake ends in one message on stderr and exit code 2."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from snippet.errors import UserError

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: same shape as ours, exit code 2
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="snippet", description="Generate and instantiate activity snippets.")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    compile_ = commands.add_parser("compile", help="check a venue spec and print its constraint table")
    compile_.add_argument("spec", help="venue spec (YAML)")
    compile_.add_argument("--json", action="store_true", help="print JSON instead of a table")
    compile_.add_argument("--keyframes", metavar="FILE",
                          help="also list the constraint instances this keyframe file yields")
    compile_.set_defaults(run=_compile)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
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


# -- compile -----------------------------------------------------------------------------------------


def _compile(args) -> int:
    from constraints.compiler import compile_constraints
    from dsl.describe import describe_categories, describe_rules, describe_templates
    from dsl.spec import load_spec
    from snippet.io import read_snippet

    spec = load_spec(args.spec)
    compiled = None
    if args.keyframes:
        snippet = read_snippet(args.keyframes)
        if snippet.venue != spec.venue:
            raise UserError(f"{args.keyframes}: $.venue: the keyframes are for venue {snippet.venue!r}, "
                            f"the spec is for {spec.venue!r}")
        try:
            compiled = compile_constraints(spec, snippet.keyframes)
        except UserError as error:
            raise UserError(f"{args.keyframes}: {error}") from None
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
    rows = [[r["edge"], r["kind"] + (" (aux)" if r["auxiliary"] else ""), _num(r["D"]), _num(r["lambda"]),
             r["distance"] or r["suitability"], r["conditions"]] for r in templates]
    print(format_table(["edge category", "kind", "D", "λ", "distance d(u,v) / suitability s(u,v)", "conditions"],
                       rows))
    rules = describe_rules(spec)

    def scope(rule):
        return f" (edges: {', '.join(rule['edges'])})" if rule["edges"] else ""

    lines = [f"  side: {r['side']} of v when {r['when']}{scope(r)}" for r in rules["sides"]]
    lines += [f"  region: v.{r['point']} when {r['when']}{scope(r)}" for r in rules["regions"]]
    lines += [f"  surface: on {', '.join(r['on'])} when {r['when']}" for r in rules["surfaces"]]
    lines += [f"  implicit {r['name']!r}: add {r['add']!r} when {r['when']}" for r in rules["implicit"]]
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


def _instance_row(c) -> dict:
    return {"frame": c.frame, "u": c.u, "v": c.v, "edge": c.edge, "template": c.template, "kind": c.kind,
            "implicit": c.implicit}


def _num(x) -> str:
    if x is None:
        return ""
    return f"{x:g}" if isinstance(x, float | int) else str(x)


def format_table(header: list[str], rows: list[list[str]]) -> str:
    """A plain-text table with aligned columns.

    >>> print(format_table(["a", "bb"], [["xyz", "1"]]))
    a    bb
    ---  --
    xyz  1
    """
    widths = [max(len(str(cell)) for cell in column) for column in zip(header, *rows, strict=True)]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
             for row in [header, ["-" * w for w in widths], *rows]]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
