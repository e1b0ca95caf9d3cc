"""The types of the expression language: what each function, operator and attribute takes and gives.

Types: ``scalar``, ``point`` (a 3D position), ``vector`` (a 3D direction), ``shape`` (a boundary,
side or surface of an instance). Position-dependent values are *dynamic*; ``radius``, ``height`` and
numbers are *static* and may appear in a template's target distance ``D``.
"""

from __future__ import annotations

SCALAR, POINT, VECTOR, SHAPE = "scalar", "point", "vector", "shape"

# function name -> list of (argument types, result type); "*" after the last type repeats it
FUNCTIONS: dict[str, list[tuple[tuple[str, ...], str]]] = {
    "dist": [((POINT, POINT), SCALAR), ((POINT, SHAPE), SCALAR)],
    "dist3": [((POINT, POINT), SCALAR)],
    "dot": [((VECTOR, VECTOR), SCALAR)],
    "dir": [((POINT, POINT), VECTOR)],
    "norm": [((VECTOR,), SCALAR)],
    "unit": [((VECTOR,), VECTOR)],
    "nearest": [((SHAPE, POINT), POINT)],
    "normal": [((SHAPE, POINT), VECTOR)],
    "exp": [((SCALAR,), SCALAR)],
    "log": [((SCALAR,), SCALAR)],
    "sqrt": [((SCALAR,), SCALAR)],
    "abs": [((SCALAR,), SCALAR)],
    "cos": [((SCALAR,), SCALAR)],
    "sin": [((SCALAR,), SCALAR)],
    "min": [((SCALAR, SCALAR, "*"), SCALAR)],
    "max": [((SCALAR, SCALAR, "*"), SCALAR)],
    "clip": [((SCALAR, SCALAR, SCALAR), SCALAR)],
}

FUNCTION_HELP = {
    "dist": "planar distance between two points, or from a point to a shape (0 inside a closed shape)",
    "dist3": "3D distance between two points",
    "dot": "dot product of two vectors",
    "dir": "unit planar direction from the first point to the second",
    "norm": "length of a vector",
    "unit": "a vector scaled to unit length",
    "nearest": "the point of a shape's boundary nearest to a point",
    "normal": "outward unit normal of a shape's boundary at the point nearest to a point",
    "exp": "e to the power x", "log": "natural logarithm", "sqrt": "square root", "abs": "absolute value",
    "cos": "cosine (radians)", "sin": "sine (radians)",
    "min": "smallest of two or more scalars", "max": "largest of two or more scalars",
    "clip": "clip(x, lo, hi): x limited to [lo, hi]",
}

CONSTANTS = {"pi": 3.141592653589793}

# attribute -> (result type, takes a label?, static?, what it needs on the category)
ATTRIBUTES: dict[str, tuple[str, str, bool, str | None]] = {
    "position": (POINT, "no", False, None),
    "p": (POINT, "no", False, None),
    "forward": (VECTOR, "no", False, None),
    "head_forward": (VECTOR, "no", False, "head"),
    "head": (POINT, "no", False, "head"),
    "hand": (POINT, "no", False, "hand"),
    "seat": (POINT, "no", False, "seat"),
    "boundary": (SHAPE, "no", False, None),
    "footprint": (SHAPE, "no", False, None),
    "side": (SHAPE, "required", False, "sides"),
    "top": (SHAPE, "optional", False, "tops"),
    "radius": (SCALAR, "no", True, None),
    "height": (SCALAR, "no", True, None),
}

ATTRIBUTE_HELP = {
    "position": "the instance's position p (on the floor for characters and furniture)",
    "p": "short for position",
    "forward": "the body (or object) forward unit vector f",
    "head_forward": "a character's head forward unit vector f^head (body yaw plus head yaw)",
    "head": "a character's head point",
    "hand": "a character's hand point (where held items go)",
    "seat": "the seat point of a seat (where a sitter goes)",
    "boundary": "the footprint's boundary as a closed shape",
    "footprint": "same as boundary",
    "side": "side(name): a named side of the footprint (a box has front, back, left, right)",
    "top": "top or top(name): a top surface, a closed shape at its height",
    "radius": "the bounding-circle radius (static)",
    "height": "the instance's height: the top of its highest band (static)",
}

# binary operators: (left type, op, right type) -> result type
OPERATORS: dict[tuple[str, str, str], str] = {}
for _op in "+-*/^":
    OPERATORS[(SCALAR, _op, SCALAR)] = SCALAR
OPERATORS.update({
    (POINT, "-", POINT): VECTOR,
    (POINT, "+", VECTOR): POINT,
    (VECTOR, "+", POINT): POINT,
    (POINT, "-", VECTOR): POINT,
    (VECTOR, "+", VECTOR): VECTOR,
    (VECTOR, "-", VECTOR): VECTOR,
    (SCALAR, "*", VECTOR): VECTOR,
    (VECTOR, "*", SCALAR): VECTOR,
    (VECTOR, "/", SCALAR): VECTOR,
})


def match_call(name: str, arg_types: tuple[str, ...]) -> str | None:
    """The result type of ``name(args)``, or ``None`` when no signature matches.

    >>> match_call("dist", ("point", "shape")), match_call("max", ("scalar",) * 4), match_call("dot", ())
    ('scalar', 'scalar', None)
    """
    for params, result in FUNCTIONS[name]:
        if params and params[-1] == "*":
            fixed = params[:-1]
            if len(arg_types) >= len(fixed) and all(a == fixed[min(i, len(fixed) - 1)]
                                                    for i, a in enumerate(arg_types)):
                return result
        elif tuple(arg_types) == params:
            return result
    return None


def describe_signatures(name: str) -> str:
    """``dist(point, point) | dist(point, shape)``."""
    texts = []
    for params, _ in FUNCTIONS[name]:
        shown = [p if p != "*" else "..." for p in params]
        texts.append(f"{name}({', '.join(shown)})")
    return " | ".join(texts)
