"""Every position and orientation template of every shipped spec is zero exactly when its relation holds and
grows with the violation (property tests, hypothesis).

The cases come from the specs themselves: each template, for the category pairs it may apply to, after the
spec's side and region rules. The cost under test is the one a spec author sees, ``constraints.testing``;
what it should be comes from a small, separate reading of the template's expression (:class:`Oracle`) with
plain floats, on the spec's declared geometry.

- Position (Eq. 6): u is placed at the point its distance is measured to (a point of v, or the nearest
  point of a shape of v) and moved away along a ray (along the shape's outward normal) by r; the cost is
  0 while d <= λD and 1 - exp(λD - d) beyond, so it grows strictly with r.
- Orientation (Eq. 7): s is a dot product of a forward vector of one instance and a direction the spec
  derives from the other poses; turning that instance (its head, for ``head_forward``) to face the
  direction gives cost 0, turning it a further angle a gives (1 - cos a) / 2, growing on [0, π].
"""

import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from constraints.testing import costs, place
from dsl import ast
from dsl.spec import load_spec

# the shipped specs, and the docs' examples (the café terrace's 'at least' template among them)
SPEC_PATHS = sorted(str(p) for p in [*Path("specs").glob("*.yaml"), *Path("docs/examples").glob("*.yaml")])
SPECS = {path: load_spec(path) for path in SPEC_PATHS}
PROPERTY = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                            HealthCheck.filter_too_much])


def facts_for(edge):
    """What the one-keyframe description of ``constraints.testing`` knows: u -> v has ``edge``, nothing else."""
    return lambda when, category, anyone=False, others=False: when == "has" and category == edge and not others


def cases(kind):
    for path, spec in SPECS.items():
        for edge in spec.edges.values():
            for template in edge.templates:
                if template.kind != kind:
                    continue
                facts = facts_for(edge.name)
                pairs = [(u, v) for u, v in spec.pairs(edge, template)
                         if spec.condition(edge.when, u, v, facts) and spec.condition(template.when, u, v, facts)]
                PAIRS[path, edge.name, template.name] = pairs
                yield pytest.param(path, edge.name, template.name, id=f"{Path(path).stem}/{edge.name}/{template.name}")


PAIRS = {}  # (spec, edge, template) -> the category pairs it applies to
POSITION_CASES = list(cases("position"))
ORIENTATION_CASES = list(cases("orientation"))


def test_every_shipped_spec_has_cases():
    assert "specs/restaurant.yaml" in SPECS
    for path in SPECS:
        assert any(p.values[0] == path for p in POSITION_CASES), path
        assert any(p.values[0] == path for p in ORIENTATION_CASES), path
    assert all(PAIRS.values()), "a template that applies to no pair"


# -- the oracle: the template's expression read with plain floats ---------------------------------------------


class Ambiguous(Exception):
    """The nearest point of a shape is not unique (inside, equally near two sides): the normal there is a
    tie-break's."""


class Shape:
    """A shape in the world: closed polygon, open polyline or circle, at a height."""

    def __init__(self, kind, z, segments=(), centre=None, radius=0.0, inside=None):
        self.kind, self.z, self.segments, self.centre, self.radius = kind, z, list(segments), centre, radius
        self.inside_point = inside  # the owner's footprint centre: open polylines face away from it

    def nearest(self, p):
        """Nearest boundary point, its distance, and the outward unit normal there: beyond the nearest
        segment's outer side, the direction from that point to p (a corner is faced as a corner)."""
        if self.kind == "circle":
            dx, dy = p[0] - self.centre[0], p[1] - self.centre[1]
            length = math.hypot(dx, dy)
            ux, uy = (dx / length, dy / length) if length > 1e-12 else (1.0, 0.0)
            point = (self.centre[0] + self.radius * ux, self.centre[1] + self.radius * uy)
            return point, abs(length - self.radius), (ux, uy)
        found = []
        for (ax, ay), (bx, by) in self.segments:
            ex, ey = bx - ax, by - ay
            t = max(0.0, min(1.0, ((p[0] - ax) * ex + (p[1] - ay) * ey) / (ex * ex + ey * ey)))
            qx, qy = ax + t * ex, ay + t * ey
            length = math.hypot(ex, ey)
            nx, ny = ey / length, -ex / length  # outward for a counter-clockwise polygon
            if self.kind == "open":
                mx, my = (ax + bx) / 2 - self.inside_point[0], (ay + by) / 2 - self.inside_point[1]
                if nx * mx + ny * my < 0:
                    nx, ny = -nx, -ny
            found.append((math.hypot(p[0] - qx, p[1] - qy), (qx, qy), (nx, ny)))
        found.sort(key=lambda f: f[0])
        distance, point, normal = found[0]
        beyond = (p[0] - point[0]) * normal[0] + (p[1] - point[1]) * normal[1]
        if distance > 1e-6 and beyond > 1e-6 * distance:
            return point, distance, ((p[0] - point[0]) / distance, (p[1] - point[1]) / distance)
        if len(found) > 1 and found[1][0] - found[0][0] < 1e-6 and found[1][2] != found[0][2]:
            raise Ambiguous
        return point, distance, normal

    def signed_distance(self, p):
        """Distance to the boundary, negative inside."""
        d = self.nearest_distance(p)
        return -d if self.contains(p) else d

    def nearest_distance(self, p):
        if self.kind == "circle":
            return abs(math.hypot(p[0] - self.centre[0], p[1] - self.centre[1]) - self.radius)
        best = math.inf
        for (ax, ay), (bx, by) in self.segments:
            ex, ey = bx - ax, by - ay
            t = max(0.0, min(1.0, ((p[0] - ax) * ex + (p[1] - ay) * ey) / (ex * ex + ey * ey)))
            best = min(best, math.hypot(p[0] - ax - t * ex, p[1] - ay - t * ey))
        return best

    def distance(self, p):
        return 0.0 if self.contains(p) else self.nearest_distance(p)

    def overhang(self, inner):
        """How far the shape ``inner`` reaches outside this one: a circle's radius beyond its centre's
        signed distance, a polygon's farthest corner."""
        if inner.kind == "circle":
            return max(self.signed_distance(inner.centre) + inner.radius, 0.0)
        corners = [a for a, _ in inner.segments] + ([inner.segments[-1][1]] if inner.kind == "open" else [])
        return max(self.distance(c) for c in corners)

    def contains(self, p):
        if self.kind == "circle":
            return math.hypot(p[0] - self.centre[0], p[1] - self.centre[1]) <= self.radius
        if self.kind == "open":
            return False
        crossings = 0
        for (ax, ay), (bx, by) in self.segments:
            if (ay > p[1]) != (by > p[1]) and p[0] < ax + (p[1] - ay) * (bx - ax) / (by - ay):
                crossings += 1
        return crossings % 2 == 1


def world(pose, local):
    x, y, _, yaw, _ = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return x + c * local[0] - s * local[1], y + s * local[0] + c * local[1]


def closed_shape(footprint, pose, z):
    polygon = footprint.polygon()
    if polygon is None:
        return Shape("circle", z, centre=world(pose, footprint.offset), radius=footprint.radius)
    corners = [world(pose, p) for p in polygon]
    return Shape("closed", z, zip(corners, corners[1:] + corners[:1], strict=True))


class Oracle:
    """Evaluates a template's expression for one u -> v placement."""

    def __init__(self, u_category, v_category, u_pose, v_pose):
        self.categories = {"u": u_category, "v": v_category}
        self.poses = {"u": u_pose, "v": v_pose}

    def attribute(self, node):
        who = node.target.name
        category, pose = self.categories[who], self.poses[who]
        x, y, z, yaw, head = pose
        name = node.name
        if name in ("position", "p"):
            return (x, y, z)
        if name == "forward":
            return (math.cos(yaw), math.sin(yaw), 0.0)
        if name == "head_forward":
            return (math.cos(yaw + head), math.sin(yaw + head), 0.0)
        if name in ("head", "hand", "seat"):
            anchor = getattr(category, name)
            return (*world(pose, anchor.offset), z + anchor.height)
        if name in ("radius", "height"):
            return getattr(category, name)
        if name in ("boundary", "footprint"):
            return closed_shape(category.footprint, pose, z)
        if name == "side":
            points = [world(pose, p) for p in category.sides[node.label]]
            return Shape("open", z, zip(points, points[1:], strict=False),
                         inside=world(pose, category.footprint.centroid()))
        if name == "top":
            surface = category.tops[node.label] if node.label else next(iter(category.tops.values()))
            return closed_shape(surface.footprint, pose, z + surface.height)
        raise NotImplementedError(f"no oracle for the attribute {name!r}")

    def __call__(self, node):
        if isinstance(node, ast.Number):
            return node.value
        if isinstance(node, ast.Name):
            return {"pi": math.pi}[node.name]
        if isinstance(node, ast.Attr):
            return self.attribute(node)
        if isinstance(node, ast.Neg):
            value = self(node.operand)
            return tuple(-c for c in value) if isinstance(value, tuple) else -value
        if isinstance(node, ast.BinOp):
            a, b = self(node.left), self(node.right)
            if isinstance(a, tuple) and isinstance(b, tuple):  # points and vectors: + and -
                sign = 1.0 if node.op == "+" else -1.0
                return tuple(x + sign * y for x, y in zip(a, b, strict=True))
            if isinstance(a, tuple) or isinstance(b, tuple):  # a vector scaled by a number
                vector, number = (a, b) if isinstance(a, tuple) else (b, a)
                return tuple(x / number if node.op == "/" else x * number for x in vector)
            return {"+": a + b, "-": a - b, "*": a * b, "/": a / b if b else math.inf, "^": a ** b}[node.op]
        if isinstance(node, ast.Call):
            args = [self(a) for a in node.args]
            f = node.function
            if f == "dist" and isinstance(args[1], Shape):
                shape, p = args[1], args[0]
                return 0.0 if shape.contains(p) else shape.nearest(p)[1]
            if f == "dist":
                return math.hypot(args[0][0] - args[1][0], args[0][1] - args[1][1])
            if f == "nearest":
                point = args[0].nearest(args[1])[0]
                return (*point, args[0].z)
            if f == "normal":
                return (*args[0].nearest(args[1])[2], 0.0)
            if f == "overhang":
                return args[1].overhang(args[0])
            if f == "dir":
                dx, dy = args[1][0] - args[0][0], args[1][1] - args[0][1]
                length = math.hypot(dx, dy)
                return (dx / length, dy / length, 0.0) if length > 1e-12 else (0.0, 0.0, 0.0)
            if f == "dot":
                return sum(a * b for a, b in zip(args[0], args[1], strict=True))
            if f == "norm":
                return math.sqrt(sum(x * x for x in args[0]))
            if f in ("along", "across"):  # the part of a along b, and the rest
                length = math.sqrt(sum(x * x for x in args[1]))
                unit = tuple(x / length for x in args[1]) if length > 1e-12 else (0.0, 0.0, 0.0)
                t = sum(a * b for a, b in zip(args[0], unit, strict=True))
                return t if f == "along" else math.sqrt(sum((a - t * b) ** 2 for a, b in zip(args[0], unit,
                                                                                               strict=True)))
            if f == "clip":
                return min(max(args[0], args[1]), args[2])
            if f in ("min", "max"):
                return (min if f == "min" else max)(args)
            if f in ("exp", "sqrt", "cos", "sin"):
                return getattr(math, f)(args[0])
            if f == "abs":
                return abs(args[0])
            raise NotImplementedError(f"no oracle for the function {f!r}")
        raise NotImplementedError(f"no oracle for {ast.unparse(node)}")


def bound(path, edge_name, template_name, u, v):
    spec = SPECS[path]
    template = next(t for t in spec.edges[edge_name].templates if t.name == template_name)
    d, s = spec.bind(template, u, v, facts_for(edge_name))
    return spec, template, d, s


def pose(x=0.0, y=0.0, yaw=0.0, head=0.0):
    return (x, y, 0.0, yaw, head)


def placed(category, p):
    return place(category.name, p[0], p[1], z=p[2], facing=p[3], head=p[4])


def template_cost(path, edge, template, u, u_pose, v, v_pose, lam=None):
    by_template = costs(path, edge, placed(u, u_pose), placed(v, v_pose), lam=lam)
    assert template in by_template, f"{template!r} does not apply to {u.name} -> {v.name}: {sorted(by_template)}"
    return by_template[template]


ANGLES = st.floats(-math.pi, math.pi)
COORDINATES = st.floats(-2.5, 2.5)


# -- position templates ---------------------------------------------------------------------------------------


POINTS = ("position", "p", "head", "hand", "seat")


def measured(d, oracle):
    """The first ``dist(X.a, Y)`` of d: the instance X that moves ("u" or "v"), its point a, and what the
    distance is measured to: a point, or a shape (its boundary). For ``overhang(X.footprint, S)``: X's
    position, and the shape S it should lie in."""
    for node in ast.walk(d):
        if isinstance(node, ast.Call) and node.function == "overhang" and isinstance(node.args[0], ast.Attr) \
                and isinstance(node.args[0].target, ast.Name):
            return node.args[0].target.name, "position", oracle(node.args[1])
        if isinstance(node, ast.Call) and node.function == "dist" and isinstance(node.args[0], ast.Attr) \
                and isinstance(node.args[0].target, ast.Name) and node.args[0].name in POINTS:
            target = node.args[1]
            if isinstance(target, ast.Call) and target.function == "nearest":
                target = target.args[0]  # dist(p, nearest(S, p)) measures to the boundary of S
            mover = node.args[0].target.name
            if any(isinstance(n, ast.Name) and n.name == mover for n in ast.walk(target)):
                break
            return mover, node.args[0].name, oracle(target)
    raise NotImplementedError(f"no oracle placement for d = {ast.unparse(d)}")


def with_point_at(category, point_name, point, yaw):
    """The pose (facing ``yaw``) that puts the instance's point ``point_name`` over the planar ``point``."""
    offset = (0.0, 0.0) if point_name in ("position", "p") else getattr(category, point_name).offset
    c, s = math.cos(yaw), math.sin(yaw)
    return pose(point[0] - (c * offset[0] - s * offset[1]), point[1] - (s * offset[0] + c * offset[1]), yaw)


def drawn_pair(data, path, edge, template):
    u, v = data.draw(st.sampled_from(PAIRS[path, edge, template]).map(lambda p: (p[0].name, p[1].name)),
                     label="pair")
    return SPECS[path].categories[u], SPECS[path].categories[v]


@pytest.mark.parametrize("path, edge, template", POSITION_CASES)
@PROPERTY
@given(data=st.data(), fixed_at=st.tuples(COORDINATES, COORDINATES, ANGLES), start=st.tuples(COORDINATES, COORDINATES),
       away=ANGLES, mover_yaw=ANGLES)
def test_position_templates(path, edge, template, data, fixed_at, start, away, mover_yaw):
    u, v = drawn_pair(data, path, edge, template)
    _, t, d, _ = bound(path, edge, template, u, v)
    categories = {"u": u, "v": v}
    poses = {"u": pose(*fixed_at), "v": pose(*fixed_at)}
    oracle = Oracle(u, v, poses["u"], poses["v"])
    mover, point_name, target = measured(d, oracle)
    poses[mover] = with_point_at(categories[mover], "position", start, mover_yaw)
    oracle = Oracle(u, v, poses["u"], poses["v"])
    mover_point = oracle(ast.Attr(1, 1, ast.Name(1, 1, mover), point_name))
    if isinstance(target, Shape):  # from the shape's boundary, in and out along its normal
        try:
            point, _, direction = target.nearest(mover_point)
        except Ambiguous:
            assume(False)
        low = -0.5
    else:  # from the point, out along a ray
        point, direction, low = target[:2], (math.cos(away), math.sin(away)), 0.0
    D = t.D if t.D_expr is None else oracle(t.D_expr)
    radii = sorted({0.0, *data.draw(st.lists(st.floats(low, 4.0), min_size=3, max_size=6), label="r")})
    for lam in (t.lam, 2.0):
        previous = None
        for r in radii:
            poses[mover] = with_point_at(categories[mover], point_name,
                                         (point[0] + r * direction[0], point[1] + r * direction[1]), mover_yaw)
            try:
                expected_d = Oracle(u, v, poses["u"], poses["v"])(d)
            except Ambiguous:
                continue
            cost = template_cost(path, edge, template, u, poses["u"], v, poses["v"], lam=lam)
            if t.at_least:  # Eq. 6 turned round: met from D / λ on, growing as d falls short of it
                check_at_least(cost, expected_d, D / lam, previous, r)
            elif expected_d < lam * D - 1e-9:  # the relation holds: exactly zero
                assert cost == 0.0, (r, expected_d, cost)
            elif expected_d <= lam * D + 1e-12:  # on the threshold, up to rounding
                assert cost <= 1e-9, (r, expected_d, cost)
            elif expected_d > lam * D + 1e-6:  # violated: Eq. 6, strictly positive
                assert cost == pytest.approx(1 - math.exp(lam * D - expected_d), abs=1e-9), (r, expected_d)
                assert cost > 0.0
                if previous is not None and expected_d > previous[0] + 1e-6:
                    assert cost > previous[1], ("the cost must grow with the violation", r)
            if r == 0.0 and "overhang" not in ast.unparse(d):  # at the point it measures to, the distance is 0
                assert expected_d == pytest.approx(0.0, abs=1e-9)
                assert cost <= 1e-9 if not t.at_least else cost == pytest.approx(1 - math.exp(-D / lam))
            previous = (expected_d, cost)


def check_at_least(cost, d, bound, previous, r):
    """An ``at least`` template's cost: 0 while d >= D / λ, ``1 - exp(d - D/λ)`` below, growing as d falls."""
    if d > bound + 1e-9:
        assert cost == 0.0, (r, d, cost)
    elif d >= bound - 1e-12:
        assert cost <= 1e-9, (r, d, cost)
    elif d < bound - 1e-6:
        assert cost == pytest.approx(1 - math.exp(d - bound), abs=1e-9), (r, d)
        assert cost > 0.0
        if previous is not None and d < previous[0] - 1e-6:
            assert cost > previous[1], ("the cost must grow as u comes nearer", r)


# -- orientation templates ------------------------------------------------------------------------------------

YAW_DEPENDENT = {"forward", "head_forward", "head", "hand", "seat", "boundary", "footprint", "side", "top"}


def depends_on(node, who, names):
    return any(isinstance(n, ast.Attr) and isinstance(n.target, ast.Name) and n.target.name == who
               and n.name in names for n in ast.walk(node))


def turning(s):
    """The first ``dot(X.forward, B)`` of s (or ``head_forward``) where turning X (its head) moves nothing
    else in s: (X, "yaw" | "head", B)."""
    for call in ast.walk(s):
        if not (isinstance(call, ast.Call) and call.function == "dot" and len(call.args) == 2):
            continue
        for forward, other in (call.args, call.args[::-1]):
            if not (isinstance(forward, ast.Attr) and forward.name in ("forward", "head_forward")):
                continue
            who = forward.target.name
            angle = "head" if forward.name == "head_forward" else "yaw"
            moves = {"head_forward"} if angle == "head" else YAW_DEPENDENT
            uses = [n for n in ast.walk(s) if isinstance(n, ast.Attr) and isinstance(n.target, ast.Name)
                    and n.target.name == who and n.name in moves]
            if not depends_on(other, who, moves) and uses == [forward]:
                return who, angle, other
    raise NotImplementedError(f"no oracle for s = {ast.unparse(s)}: no forward vector turns alone")


def turned(p, angle, value):
    x, y, z, yaw, head = p
    if angle == "yaw":
        return (x, y, z, value, head)
    return (x, y, z, yaw, value - yaw)  # the head's world direction is body + head


@pytest.mark.parametrize("path, edge, template", ORIENTATION_CASES)
@PROPERTY
@given(data=st.data(), u_at=st.tuples(COORDINATES, COORDINATES, ANGLES, st.floats(-1, 1)),
       v_at=st.tuples(COORDINATES, COORDINATES, ANGLES, st.floats(-1, 1)),
       offsets=st.lists(st.floats(0.0, math.pi), min_size=2, max_size=5))
def test_orientation_templates(path, edge, template, data, u_at, v_at, offsets):
    u, v = drawn_pair(data, path, edge, template)
    assume(math.hypot(u_at[0] - v_at[0], u_at[1] - v_at[1]) > 0.3)
    _, _, _, s = bound(path, edge, template, u, v)
    who, angle, other = turning(s)
    poses = {"u": pose(*u_at), "v": pose(*v_at)}
    try:
        b = Oracle(u, v, poses["u"], poses["v"])(other)
    except Ambiguous:
        assume(False)
    length = math.hypot(b[0], b[1])
    assume(length > 1e-6)  # two points on top of each other have no direction
    assert length == pytest.approx(1.0, abs=1e-9), "s must compare unit vectors: facing must give s = 1"
    facing = math.atan2(b[1], b[0])
    signs = data.draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=len(offsets), max_size=len(offsets)))
    results = []
    for offset, sign in sorted(zip([0.0, math.pi, *offsets], [1.0, 1.0, *signs], strict=True)):
        turned_poses = dict(poses)
        turned_poses[who] = turned(poses[who], angle, facing + sign * offset)
        cost = template_cost(path, edge, template, u, turned_poses["u"], v, turned_poses["v"])
        expected_s = Oracle(u, v, turned_poses["u"], turned_poses["v"])(s)
        assert cost == pytest.approx((1 - min(max(expected_s, -1.0), 1.0)) / 2, abs=1e-9), (offset, sign)
        results.append((offset, cost))
    # facing: the relation holds; turned all the way round: violated; in between the cost never falls
    assert results[0] == (0.0, pytest.approx(0.0, abs=1e-12))
    assert results[-1][1] > 0.5
    for (a0, c0), (a1, c1) in zip(results, results[1:], strict=False):
        if a1 > a0 + 1e-9:
            assert c1 >= c0 - 1e-12, "the cost must not fall as the angle away from facing grows"


@pytest.mark.parametrize("path, edge, template", ORIENTATION_CASES)
def test_orientation_templates_rise_strictly_between_tolerance_and_saturation(path, edge, template):
    """Along a half turn from facing, the cost stays zero at most up to some angle (a template may allow a
    cone), then rises strictly until it is 1 (s clipped at -1) or the turn ends."""
    u, v = PAIRS[path, edge, template][0]
    _, _, _, s = bound(path, edge, template, u, v)
    who, angle, other = turning(s)
    for poses in ({"u": pose(0.0, 0.0, 0.3, 0.2), "v": pose(1.7, 0.9, 2.0, -0.4)},
                  {"u": pose(-1.1, 0.4, -2.0, 0.5), "v": pose(1.3, -0.2, 0.1, 0.0)},
                  {"u": pose(0.2, 2.0, 1.0, -0.3), "v": pose(0.0, -0.5, -1.4, 0.6)}):
        try:
            b = Oracle(u, v, poses["u"], poses["v"])(other)
            break
        except Ambiguous:  # a corner: try another placement
            continue
    facing = math.atan2(b[1], b[0])
    values = []
    for k in range(61):
        turned_poses = dict(poses)
        turned_poses[who] = turned(poses[who], angle, facing + math.pi * k / 60)
        values.append(template_cost(path, edge, template, u, turned_poses["u"], v, turned_poses["v"]))
    first_positive = next(k for k, c in enumerate(values) if c > 0)
    assert first_positive < 60 and all(c == pytest.approx(0.0, abs=1e-12) for c in values[:first_positive])
    for a, b in zip(values[first_positive - 1:], values[first_positive:], strict=False):
        assert b > a or a == pytest.approx(1.0, abs=1e-12)
    assert values[-1] == pytest.approx(1.0, abs=1e-9)
