"""A plain-data summary of a checked spec: what ``snippet compile`` prints as a table or JSON."""

from __future__ import annotations

from dsl import ast
from dsl.spec import Spec


def _text(node) -> str:
    return "" if node is None else ast.unparse(node)


def describe_templates(spec: Spec) -> list[dict]:
    """One row per template (and one per status category).

    Examples
    --------
    >>> from dsl.spec import load_spec
    >>> rows = describe_templates(load_spec("specs/restaurant.yaml"))
    >>> sorted({r["kind"] for r in rows})
    ['attachment', 'orientation', 'position', 'status']
    >>> [(r["kind"], r["conditions"]) for r in rows if r["edge"] == "hold"]
    [('attachment', 'u is character and v is item')]
    >>> [(r["template"], r["tolerance"], r["tolerance unit"]) for r in rows if r["edge"] == "talk to"]
    [('head towards', 15.0, 'degrees'), ('body towards', 60.0, 'degrees'), ('position', 0.01005, 'm')]
    """
    rows = []
    for edge in spec.edges.values():
        if edge.is_self:
            rows.append({"edge": edge.name, "template": "", "kind": "status", "D": None, "lambda": None,
                         "distance": "", "suitability": "", "conditions": "", "reverse": None,
                         "weight": None, "auxiliary": False, "at least": False, "tolerance": None,
                         "tolerance unit": None})
            continue
        rows.extend(_row(edge.name, t, edge.when, edge.reverse) for t in edge.templates)
    for rule in spec.placement:  # templates of one instance alone: its edge column names the rule
        rows.extend(_row(f"placement: {rule.name}", t, rule.when, None) for t in rule.templates)
    return rows


def _row(edge: str, t, when, reverse) -> dict:
    """The table row of one template of an edge category (or a placement rule) whose own ``when`` is ``when``."""
    parts = [c for c in (when, t.when) if c is not None]
    conditions = " and ".join(
        f"({_text(c)})" if len(parts) > 1 and isinstance(c, ast.BoolOp) and c.op == "or" else _text(c)
        for c in parts)
    if t.between:  # a placement between keyframes: say what v is
        conditions = (f"{conditions}; " if conditions else "") + "v is u in the keyframe before"
    extra = ""
    if t.kind == "attachment":
        extra = (f"parent {t.parent}, anchor {t.anchor}" + (f", its top {t.top!r}" if t.top else "")
                 + (", free on the surface" if t.free else ""))
    return {
        "edge": edge, "template": t.name, "kind": t.kind,
        "D": (_text(t.D_expr) if t.D_expr is not None else t.D) if t.kind == "position" else None,
        "lambda": t.lam if t.kind == "position" else None,
        "distance": _text(t.d), "suitability": _text(t.s) or extra,
        "conditions": conditions, "reverse": reverse, "weight": t.weight,
        "auxiliary": t.auxiliary, "at least": t.at_least,
        # when it counts as met, in its unit (the default filled in; see Template.cost_tolerance)
        "tolerance": None if t.kind == "attachment" else round(t.met_within, 6),
        "tolerance unit": {"position": "m", "orientation": "degrees"}.get(t.kind),
    }


def describe_rules(spec: Spec) -> dict:
    return {
        "sides": [{"edges": sorted(r.edges) if r.edges else None, "when": _text(r.when), "side": r.side}
                  for r in spec.side_rules],
        "regions": [{"edges": sorted(r.edges) if r.edges else None, "when": _text(r.when), "point": r.point}
                    for r in spec.region_rules],
        "surfaces": [{"when": _text(r.when), "on": list(r.on), **({"tops": list(r.tops)} if r.tops else {})}
                     for r in spec.surface_rules],
        "implicit": [{"name": r.name, "when": _text(r.when), "add": r.add, "via": r.via} for r in spec.implicit],
        "placement": [{"name": r.name, "when": _text(r.when), "templates": [t.name for t in r.templates]}
                      for r in spec.placement],
        "doors": [{"at": list(d.at), "width": d.width} for d in spec.room.doors],
        **({"outline": [list(corner) for corner in spec.room.outline()]} if spec.room.shaped else {}),
        "descriptions": [{"name": r.name, "rule": r.describe(), "default": not r.path,
                          **({"except": sorted(r.exempt)} if r.exempt else {}),
                          **({"with": sorted(r.needs)} if r.needs else {})} for r in spec.description_rules],
    }


def describe_categories(spec: Spec) -> list[dict]:
    rows = []
    for c in spec.categories.values():
        fp = c.footprint
        if fp.shape == "box":
            shape = f"box {fp.size[0]:g} x {fp.size[1]:g}"
        elif fp.shape == "circle":
            shape = f"circle r {fp.radius:g}"
        else:
            shape = f"polygon ({len(fp.vertices)} vertices)"
        capacity = {name: top.capacity for name, top in c.tops.items() if top.capacity is not None}
        headroom = {name: top.headroom for name, top in c.tops.items() if top.headroom is not None}
        rows.append({"category": c.name, "kind": c.kind, "roles": sorted(c.roles), "footprint": shape,
                     "bands": [[b.name, b.low, b.high] for b in c.bands], "tops": sorted(c.tops),
                     **({"capacity": capacity} if capacity else {}),  # a top's, where one has a capacity
                     **({"headroom": headroom} if headroom else {}),  # a top's, where one has a headroom
                     "sides": sorted(c.sides), "radius": round(c.radius, 4)})
    return rows
