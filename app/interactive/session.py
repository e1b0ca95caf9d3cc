"""Interactive activity snippets (section 7.3): a player acts, the generator and the solver answer.

``Session(model, spec, label)`` starts an activity: the generator draws the first keyframe description
(around a real scene's instances if ``scene`` is given, section 7.4), the solver places it, and one of its
characters becomes the player's. Then, at each keyframe:

1. the player moves their character (:meth:`Session.move`, no new keyframe) and picks a symbolic action
   (:meth:`Session.actions` lists the legal ones: get an item from a dispenser, pick one up, put one on or
   in something, serve, take a product into a held container, start a status such as cooking or chopping,
   look at or talk to someone, or wait);
2. the action becomes a partial next keyframe description — the player's character's edges are the
   player's alone (where they stand: ``on the side of`` the furniture within reach; what they act on:
   ``look at``, ``in contact with``; what they hold) — whose difference from the current keyframe is turned
   into a random transition order as in section 5.4 (:func:`generator.transitions.decision_sequence`);
3. the generator completes the transition from those forced decisions (section 7.3, step 2), with the
   player's character, what the action touched and the real instances locked
   (:class:`generator.sampling.Locks`: the model never deletes them nor acts for them);
4. the solver poses the new keyframe (section 6.2) with the player's character pinned where the player
   put it (turned to what it acts on), furniture and real instances where they are, and every instance
   whose relations did not change (nor those of what it relates to) where it was; the others are placed
   afresh, warm from nothing but cheap: one keyframe, :data:`STEP_ITERATIONS` iterations.

Every action is derived from the venue's spec and the model's learnt vocabulary, not from a list per
venue: ``get`` needs a furniture whose spec ``produces`` the item and has the ``dispenser`` role, ``put``
the (item, target, edge) triple the model saw in training, statuses those the categories carry. An
illegal action — a third item in hand, acting on something that is not there or out of reach, moving a
real instance — raises :class:`IllegalAction` (a :class:`~snippet.errors.UserError`) with a message for the
player, and the session goes on unchanged.

Same model, spec, seed and actions: the same keyframes and poses.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from app.run import AllRefused, Refused, draw_accepted, keyframe_lines, spec_accepts
from app.scene import attaching_categories, locks_for
from constraints import geometry as geo
from generator.transitions import decision_sequence
from snippet.errors import UserError
from snippet.model import (
    POSTURES,
    CharacterPose,
    Edge,
    KeyframeDescription,
    Node,
    ObjectPose,
    Pose,
    Snippet,
    local_point,
    shortest_turn,
    world_point,
)
from snippet.state import pose_row
from solver.pipeline import instantiate

HANDS = 2  # items a character can hold at once
REACH = 0.6  # metres from a character's centre to what it can act on (its body radius and an arm)
EARSHOT = 3.0  # metres within which a character can talk to another
STEP_ITERATIONS = 300  # solver budget of one interactive step (one keyframe; 200 already met as many)
FIRST_ITERATIONS = 2000  # of the first keyframe, which places everything
STATUS_VERBS = {"cooking": "cook", "chopping": "chop", "pouring": "pour", "writing": "write", "cutting": "cut",
                "combing": "comb", "eating": "eat", "drinking": "drink", "ordering": "order", "mixing": "mix",
                "baking": "bake", "frying": "fry"}
SUPPORT_EDGES = ("above", "inside")  # attachment edges whose target carries the source


class IllegalAction(UserError):
    """An action the player may not take now; the message says why. The session is unchanged."""


@dataclass(frozen=True)
class Action:
    """One symbolic action of the player.

    ``verb``: ``get`` (a new ``category`` item from the dispenser ``target``), ``pick up`` (``item`` from
    where it lies), ``put`` / ``serve`` (the held ``item`` ``edge`` the ``target``: above a counter, inside a
    pot), ``take`` (the ``item`` inside ``target`` into the held container ``into``), a status verb such as
    ``cook`` / ``chop`` (``edge`` is the status; on ``target`` furniture, or on the player acting at
    ``target``), ``look at`` / ``talk to`` (``target``), ``wait``.
    """

    verb: str
    target: str | None = None
    item: str | None = None
    category: str | None = None
    edge: str | None = None
    into: str | None = None

    @property
    def text(self) -> str:
        """What the page shows: ``get onion from onion-dispenser-1``."""
        if self.verb == "get":
            return f"get {self.category} from {self.target}"
        if self.verb in ("put", "serve"):
            where = "in" if self.edge == "inside" else "on"
            return f"{self.verb} {self.item} {where} {self.target}"
        if self.verb == "pick up":
            return f"pick up {self.item}"
        if self.verb == "take":
            return f"take {self.item} from {self.target} into {self.into}"
        if self.verb == "wait":
            return "wait"
        return f"{self.verb} {self.target}" if self.target else self.verb

    def to_dict(self) -> dict:
        return {k: v for k, v in (("verb", self.verb), ("target", self.target), ("item", self.item),
                                  ("category", self.category), ("edge", self.edge), ("into", self.into))
                if v is not None}

    @classmethod
    def from_dict(cls, data) -> Action:
        if not isinstance(data, Mapping) or not isinstance(data.get("verb"), str):
            raise IllegalAction("an action is an object with a \"verb\"")
        unknown = set(data) - {"verb", "target", "item", "category", "edge", "into"}
        if unknown:
            raise IllegalAction(f"unknown action field {sorted(unknown)[0]!r}")
        for key, value in data.items():
            if value is not None and not isinstance(value, str):
                raise IllegalAction(f"action field {key!r} must be a string")
        return cls(**dict(data))


@dataclass
class Step:
    """What one step made: the new keyframe, its poses, what the model added, and how long it took."""

    action: Action
    keyframe: KeyframeDescription
    poses: dict[str, Pose]
    satisfied: int
    total: int
    seconds: dict[str, float] = field(default_factory=dict)  # generate, instantiate, total
    draws: int = 1


class Session:
    """An interactive snippet of ``label`` in the venue of ``spec`` with the generator ``model``.

    Parameters
    ----------
    model:
        A loaded checkpoint (:func:`generator.checkpoint.load_model`), its numpy model
        (:class:`generator.inference.InferenceModel`) or a torch :class:`generator.model.GraphGenerator`.
    spec:
        The venue's checked spec (:func:`dsl.spec.load_spec`).
    label:
        An activity label the model knows.
    seed:
        Seeds the generator and the solver; the same seed and actions give the same session.
    scene:
        A real scene (:class:`app.scene.Scene`) to start from: its instances stay where they are.
    player:
        The id of the player's character in the first keyframe (default: its first virtual character).
    """

    def __init__(self, model, spec, label: str, *, seed: int = 0, scene=None, player: str | None = None,
                 step_iterations: int = STEP_ITERATIONS, first_iterations: int = FIRST_ITERATIONS,
                 max_keyframes: int = 200):
        from generator.inference import InferenceModel
        from generator.sampling import Sampler

        self.model = InferenceModel.of(model)  # numpy: sampling imports no torch
        self.spec = spec
        self.label = label
        self.seed = seed
        self.scene = scene
        self.step_iterations = step_iterations
        self.max_keyframes = max_keyframes
        vocabulary = self.model.vocabulary
        if label not in vocabulary.label_index:
            raise UserError(f"unknown activity {label!r}; the model knows: "
                            f"{', '.join(repr(x) for x in vocabulary.labels)}")
        self.vocabulary = vocabulary
        self.triples = frozenset(vocabulary.triples_of(spec.venue))
        if not self.triples:
            raise UserError(f"the model never saw the {spec.venue!r} venue; it learnt {label!r} in the "
                            f"{vocabulary.venue_of(label)!r}")
        self.attaching = attaching_categories(spec)
        self.real = scene.ids if scene is not None else frozenset()
        self.sampler = Sampler(self.model, label, seed)
        self.solver_rng = np.random.default_rng(seed)
        self.keyframes: list[KeyframeDescription] = []
        self.poses: list[dict[str, Pose]] = []
        self.actions_taken: list[Action] = []
        self.steps: list[Step] = []
        self._first(player, first_iterations)

    # -- the first keyframe ------------------------------------------------------------------------------------

    def _first(self, player: str | None, iterations: int) -> None:
        init = self.scene.partial_graph() if self.scene is not None else None
        locks = locks_for(self.scene, self.spec)

        def accept(sample):
            compiled = spec_accepts(self.spec, sample.keyframes)
            chosen = self._choose_player(sample.keyframes[0], player)
            if chosen is None:
                raise Refused("no character the player could take")
            return compiled, chosen

        try:
            sample, (compiled, chosen), _ = draw_accepted(
                lambda: self.sampler.sample(1, init, locks=locks, terminate=False), accept)
        except AllRefused as refused:
            raise UserError(f"could not start {self.label!r} in the {self.spec.venue}: {refused.reasons[0]}") from None
        frame = sample.keyframes[0]
        self.player = chosen
        poses, _, _ = self._solve(compiled, self.scene.poses() if self.scene is not None else {}, iterations)
        self.keyframes.append(frame)
        self.poses.append(poses)
        self.player_pose: CharacterPose = poses[self.player]

    def _choose_player(self, frame: KeyframeDescription, wanted: str | None) -> str | None:
        characters = [n.id for n in frame.nodes if self.spec.categories[n.category].is_character]
        if wanted is not None:
            if wanted not in characters:
                raise UserError(f"the player {wanted!r} is not a character of the first keyframe; it has: "
                                f"{', '.join(characters) or 'none'}")
            if wanted in self.real:
                raise UserError(f"the player {wanted!r} is a real instance of the scene, which stays as measured; "
                                "the player takes a virtual character")
            return wanted
        virtual = [c for c in characters if c not in self.real]
        return virtual[0] if virtual else None

    # -- state ---------------------------------------------------------------------------------------------------

    @property
    def keyframe(self) -> KeyframeDescription:
        return self.keyframes[-1]

    def snippet(self) -> Snippet:
        """The session so far as an instantiated snippet (the player's last move not yet a keyframe)."""
        return Snippet(self.label, self.spec.venue, tuple(self.keyframes), tuple(self.poses),
                       f"interactive session, player {self.player}")

    def category(self, node_id: str):
        return self.spec.categories[self.keyframe.node(node_id).category]

    def held(self) -> list[str]:
        """What the player's character holds now."""
        return [e.target for e in self.keyframe.edges if e.source == self.player and "hold" in e.categories]

    def view_poses(self) -> dict[str, Pose]:
        """The current keyframe's poses with the player's character where the player moved it since, and what
        it holds at its hand (a copy; computed once per keyframe and player pose)."""
        return dict(self._cached_view())

    def _cached_view(self) -> dict[str, Pose]:
        key = (len(self.keyframes), self.player_pose)
        cached = getattr(self, "_view", None)
        if cached is None or cached[0] != key:
            self._view = cached = (key, self._view_poses())
        return cached[1]

    def _view_poses(self) -> dict[str, Pose]:
        poses = dict(self.poses[-1])
        before = poses[self.player]
        poses[self.player] = self.player_pose
        for item in self.held():
            old = poses.get(item)
            if old is None:
                continue
            # the same offset in the holder's frame as in the keyframe
            x, y = world_point(self.player_pose, *local_point(before, old.position[0], old.position[1]))
            poses[item] = ObjectPose((x, y, old.position[2]), old.orientation + self.player_pose.body - before.body)
        return poses

    # -- geometry ----------------------------------------------------------------------------------------------

    def _pose_of(self, node_id: str) -> Pose:
        return self._cached_view()[node_id]

    def distance(self, node_id: str) -> float:
        """From the player's character's centre to ``node_id``'s footprint (0 inside it), in metres."""
        x, y, _ = self.player_pose.position
        return _footprint_distance((x, y), self.category(node_id), self._pose_of(node_id))

    def _in_reach(self, node_id: str) -> bool:
        return self.distance(node_id) <= REACH

    def support_of(self, item: str) -> tuple[str, str] | None:
        """(edge, target) of what carries ``item`` now (above a counter, inside a pot), if anything."""
        for e in self.keyframe.edges:
            if e.source == item and not e.is_self:
                for c in SUPPORT_EDGES:
                    if c in e.categories:
                        return c, e.target
        return None

    def _holder_of(self, item: str) -> str | None:
        for e in self.keyframe.edges:
            if e.target == item and "hold" in e.categories:
                return e.source
        return None

    # -- actions -----------------------------------------------------------------------------------------------

    def actions(self) -> list[Action]:
        """Every action the player may take now, in a stable order."""
        frame, player = self.keyframe, self.player
        me = frame.node(player).category
        held = self.held()
        out: list[Action] = []
        ids = [n.id for n in frame.nodes if n.id != player]
        reach = {n: self._in_reach(n) for n in ids}
        labels = set(self.vocabulary.categories_of(self.label))
        for node_id in ids:
            category = self.spec.categories[frame.node(node_id).category]
            if not reach[node_id]:
                continue
            if category.kind == "furniture" and "dispenser" in category.roles and len(held) < HANDS:
                for produced in sorted(category.produces):
                    if produced in labels and (me, produced, "hold") in self.triples:
                        out.append(Action("get", target=node_id, category=produced))
            if category.kind == "item" and node_id not in held and node_id not in self.real \
                    and self._holder_of(node_id) is None and len(held) < HANDS \
                    and (me, category.name, "hold") in self.triples:
                out.append(Action("pick up", item=node_id))
        for item in held:
            item_category = frame.node(item).category
            for node_id in ids:
                if node_id == item or not reach[node_id]:
                    continue
                target = self.spec.categories[frame.node(node_id).category]
                for edge in SUPPORT_EDGES:
                    if (item_category, target.name, edge) in self.triples and self._holder_of(node_id) is None:
                        verb = "serve" if "serving" in target.roles else "put"
                        out.append(Action(verb, target=node_id, item=item, edge=edge))
            # a product inside something within reach, into the held container (a soup into a dish)
            for node_id in ids:
                support = self.support_of(node_id)
                if support is None or support[1] == item or not reach[support[1]] or node_id in self.real or \
                        self.category(support[1]).kind != "furniture":
                    continue
                if (frame.node(node_id).category, item_category, "inside") in self.triples:
                    out.append(Action("take", target=support[1], item=node_id, into=item))
        statuses = {e.source: set(e.categories) for e in frame.edges if e.is_self}
        for node_id in ids:
            category = frame.node(node_id).category
            if not reach[node_id] or self.spec.categories[category].kind != "furniture" or node_id in self.real:
                continue
            for status in self.vocabulary.statuses:
                if (category, category, status) in self.triples and status not in statuses.get(node_id, ()):
                    out.append(Action(STATUS_VERBS.get(status, status), target=node_id, edge=status))
        # the player's own activity statuses (chop, eat, write): at an item lying within reach (the honeycomb on
        # the chopping board), or with nothing in particular when no item lies there
        lying = [n for n in ids if reach[n] and self.category(n).kind == "item" and self._holder_of(n) is None
                 and self.support_of(n) is not None]
        for status in self.vocabulary.statuses:
            if status in POSTURES or (me, me, status) not in self.triples:
                continue
            verb = STATUS_VERBS.get(status, status)
            out.extend(Action(verb, target=n, edge=status) for n in lying)
            if not lying:
                out.append(Action(verb, edge=status))
        for node_id in ids:
            category = frame.node(node_id).category
            if not self.spec.categories[category].is_character:
                continue
            near = self.distance(node_id) <= EARSHOT
            for verb in ("look at", "talk to"):
                if (me, category, verb) in self.triples and (verb == "look at" or near):
                    out.append(Action(verb, target=node_id))
        out.append(Action("wait"))
        return list(dict.fromkeys(out))  # one entry per action (a status on a pot and on its chef read alike)

    def _check(self, action: Action) -> None:
        """Why ``action`` is illegal now, as :class:`IllegalAction`; nothing if it is legal."""
        frame = self.keyframe
        for role in ("target", "item", "into"):
            node_id = getattr(action, role)
            if node_id is not None and node_id not in frame:
                raise IllegalAction(f"there is no {node_id!r} in the {self.spec.venue} now")
        if action.verb in ("get", "pick up") and len(self.held()) >= HANDS:
            raise IllegalAction(f"{self.player}'s hands are full (holding {' and '.join(self.held())}): put "
                                "something down first")
        moved = action.item if action.verb in ("pick up", "take") else None
        if moved is not None and moved in self.real:
            raise IllegalAction(f"{moved!r} is a real {frame.node(moved).category}: the player cannot move it")
        if action.verb in ("put", "serve") and action.item not in self.held():
            raise IllegalAction(f"{self.player} does not hold {action.item!r}")
        if action.verb == "take" and action.into not in self.held():
            raise IllegalAction(f"{self.player} does not hold {action.into!r}")
        for node_id in (action.target, action.item if action.verb == "pick up" else None):
            if node_id is not None and action.verb not in ("look at", "talk to") and not self._in_reach(node_id):
                raise IllegalAction(f"{node_id!r} is {self.distance(node_id):.1f} m away: walk to it first")
        if action not in self.actions():
            raise IllegalAction(f"{action.text!r} is not something {self.player} can do in {self.label!r} now")

    # -- the partial next keyframe -----------------------------------------------------------------------------

    def partial(self, action: Action) -> tuple[KeyframeDescription, set[str], set[str]]:
        """The current keyframe with the player's action applied (section 7.3, step 1); the ids the model may
        not act for in this transition (the player, what they hold or moved: :class:`~generator.sampling.Locks`
        ``nodes``), and the ids it must only keep (what the action was done at: ``kept``)."""
        frame, player = self.keyframe, self.player
        me = frame.node(player).category
        nodes = list(frame.nodes)
        edges: dict[tuple[str, str], set[str]] = {(e.source, e.target): set(e.categories) for e in frame.edges}
        fixed = {(e.source, e.target) for e in frame.edges if e.fixed}
        touched = {player}

        def drop(u, v, c):
            if c in edges.get((u, v), ()):
                edges[(u, v)].discard(c)

        def add(u, v, c):
            edges.setdefault((u, v), set()).add(c)

        # the player's own edges are rebuilt: what they hold stays, where they are and look is new; a seated
        # player who has not moved stays seated (their seat, posture and place at the table)
        seated = self.seated() and not self._moved()
        for (u, v), cats in edges.items():
            if u == player:
                if u == v:
                    keep = set(POSTURES) if seated else set()
                else:
                    keep = {"hold", "sit on", "on the side of"} if seated else {"hold"}
                cats &= keep
        held = set(self.held())
        if action.verb == "get":
            new_id = self._new_id(action.category)
            nodes.append(Node(new_id, action.category))
            add(player, new_id, "hold")
            touched.add(new_id)
        elif action.verb == "pick up":
            for (u, v), cats in edges.items():
                if u == action.item and u != v:
                    cats -= set(SUPPORT_EDGES) | {"belong"}
            add(player, action.item, "hold")
            touched.add(action.item)
        elif action.verb in ("put", "serve"):
            drop(player, action.item, "hold")
            add(action.item, action.target, action.edge)
            touched.add(action.item)
            held.discard(action.item)
        elif action.verb == "take":
            for c in SUPPORT_EDGES:
                drop(action.item, action.target, c)
            add(action.item, action.into, "inside")
            touched |= {action.item, action.into}
        elif action.edge is not None and action.target is not None and \
                self.spec.categories[frame.node(action.target).category].kind == "furniture" and \
                (frame.node(action.target).category,) * 2 + (action.edge,) in self.triples:
            add(action.target, action.target, action.edge)  # the pot starts cooking
        elif action.edge is not None:
            add(player, player, action.edge)  # the player chops
        touched |= held
        # where the player stands and what they face
        spot = None if seated else self._furniture_at(action)
        if spot is not None and (me, frame.node(spot).category, "on the side of") in self.triples:
            add(player, spot, "on the side of")
        focus = self._acted_at(action)
        if focus is not None:
            category = frame.node(focus).category
            if action.verb != "talk to" and (me, category, "look at") in self.triples:
                add(player, focus, "look at")
            if action.verb not in ("look at", "talk to", "wait") and (me, category, "in contact with") in self.triples:
                add(player, focus, "in contact with")
            if action.verb == "talk to":
                add(player, focus, "talk to")
        if (me, me, "standing") in self.triples and not any(
                c in POSTURES for c in edges.get((player, player), ())):
            add(player, player, "standing")
        keep_ids = {n.id for n in nodes}
        # what the action was done at, and whatever the player's edges point at, is only kept: never deleted
        kept = ({x for x in (action.target, action.into) if x is not None}
                | {v for (u, v), c in edges.items() if u == player and c}) - touched
        out = KeyframeDescription(
            tuple(nodes),
            tuple(Edge(u, v, frozenset(c), (u, v) in fixed) for (u, v), c in edges.items()
                  if c and u in keep_ids and v in keep_ids))
        return out, touched, kept

    def seated(self) -> bool:
        """Whether the player's character sits on something in the current keyframe."""
        return any(e.source == self.player and "sit on" in e.categories for e in self.keyframe.edges)

    def _moved(self) -> bool:
        """Whether the player moved their character since the current keyframe."""
        before = self.poses[-1][self.player]
        return before.position != self.player_pose.position or before.body != self.player_pose.body

    def _acted_at(self, action: Action) -> str | None:
        """What the player turns to and touches: the action's target, except for an item that lies on something
        (picked up, chopped), where it is the furniture under it."""
        item = action.item if action.verb == "pick up" else action.target if action.edge in self.vocabulary.statuses \
            else None
        if item is not None and item in self.keyframe and self.category(item).kind == "item":
            support = self.support_of(item)
            return support[1] if support is not None else item
        return action.target

    def _furniture_at(self, action: Action | None = None) -> str | None:
        """The furniture the player stands at: the one the action is done at (the dispenser, the pot; where a
        picked-up item lay) when within reach, else the nearest one within reach."""
        at = self._acted_at(action) if action is not None else None
        if at is not None and at in self.keyframe and self.category(at).kind == "furniture" and self._in_reach(at):
            return at
        best, best_d = None, REACH
        for node in self.keyframe.nodes:
            if self.spec.categories[node.category].kind == "furniture":
                d = self.distance(node.id)
                if d <= best_d:
                    best, best_d = node.id, d
        return best

    def _new_id(self, category: str) -> str:
        stem = "-".join(category.lower().split())
        used = {n.id for f in self.keyframes for n in f.nodes} | self.sampler.used_ids
        n = 1
        while f"{stem}-{n}" in used:
            n += 1
        return f"{stem}-{n}"

    # -- moving and stepping -----------------------------------------------------------------------------------

    def move(self, x: float, y: float, body: float | None = None) -> CharacterPose:
        """Put the player's character at ``(x, y)`` facing ``body`` (radians; default: the way it moved).
        No keyframe is made; the next action happens there. Refused (:class:`IllegalAction`) outside the room
        or into furniture or another character."""
        values = (x, y) + ((body,) if body is not None else ())
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values):
            raise IllegalAction("a move needs finite numbers")
        me = self.spec.categories[self.keyframe.node(self.player).category]
        radius = me.radius
        hx, hy = self.spec.room_size[0] / 2 - radius, self.spec.room_size[1] / 2 - radius
        inside = (self.spec.room.depth((x, y)) >= radius if self.spec.room.shaped  # an outline's own floor
                  else -hx <= x <= hx and -hy <= y <= hy)
        if not inside:
            raise IllegalAction(f"({x:.2f}, {y:.2f}) is outside the {self.spec.venue}")
        poses = self.view_poses()
        held = set(self.held())
        seat = {e.target for e in self.keyframe.edges if e.source == self.player and "sit on" in e.categories}
        for node in self.keyframe.nodes:
            if node.id == self.player or node.id in held or node.id in seat:  # one gets up from one's own chair
                continue
            category = self.spec.categories[node.category]
            if category.kind == "item":
                continue
            # a chair is pulled back by its sitter's own motion, furniture and people block
            gap = _footprint_distance((x, y), category, poses[node.id])
            if gap < radius - 0.05:
                raise IllegalAction(f"{self.player} would bump into {node.id}")
        px, py, pz = self.player_pose.position
        if body is None:
            body = math.atan2(y - py, x - px) if (x, y) != (px, py) else self.player_pose.body
        self.player_pose = CharacterPose((float(x), float(y), pz), float(body), 0.0)
        return self.player_pose

    def step(self, action: Action | Mapping) -> Step:
        """Take ``action`` (section 7.3): the partial next keyframe, completed by the generator, posed by the solver.

        Raises :class:`IllegalAction` (and changes nothing) if the action is not legal now."""
        from generator.sampling import Locks

        started = time.perf_counter()
        if not isinstance(action, Action):
            action = Action.from_dict(action)
        if len(self.keyframes) >= self.max_keyframes:
            raise IllegalAction(f"the session has reached its {self.max_keyframes} keyframes")
        self._check(action)
        partial, touched, kept = self.partial(action)
        # the player's changes as decisions, in a random order of each module (section 5.4)
        forced = decision_sequence(self.keyframe, partial, rng=self.sampler.rng)
        # what the player's decisions name stays for them: the model may not delete the pot the player just
        # stopped standing at before the forced deletion of that edge comes
        named = {x for d in forced for x in (getattr(d, "source", None), getattr(d, "target", None),
                                              getattr(d, "node", None)) if x is not None and x in self.keyframe}
        locks = Locks(frozenset(touched) | self.real, self.attaching, frozenset(kept | named) - frozenset(touched))
        try:
            sample, compiled, refused = draw_accepted(
                lambda: self.sampler.sample(1, history=self.keyframes, forced=forced, locks=locks, terminate=False),
                lambda sample: spec_accepts(self.spec, sample.keyframes))
        except AllRefused as failed:
            raise IllegalAction(f"the activity cannot go on from {action.text!r}: {failed.reasons[0]}") from None
        frame = sample.keyframes[0]
        generated = time.perf_counter()
        pinned = self._pins(frame, action)
        poses, satisfied, total = self._solve(compiled, pinned, self.step_iterations)
        done = time.perf_counter()
        self.keyframes.append(frame)
        self.poses.append(poses)
        self.player_pose = poses[self.player]
        self.actions_taken.append(action)
        step = Step(action, frame, poses, satisfied, total,
                    {"generate": generated - started, "instantiate": done - generated, "total": done - started},
                    len(refused) + 1)
        self.steps.append(step)
        return step

    def _pins(self, frame: KeyframeDescription, action: Action) -> dict[str, Pose]:
        """What stays where it is in the new keyframe: the player (turned to what they act on), furniture, real
        instances, and every instance whose own relations and those of what it relates to did not change."""
        before = self.keyframe
        old = self.view_poses()
        pins: dict[str, Pose] = {self.player: self._player_pose_for(frame, action, old)}
        if self.scene is not None:
            pins.update({i: p for i, p in self.scene.poses().items() if i in frame})
        present = {n.id for n in frame.nodes}

        def relations(g: KeyframeDescription, node_id: str) -> frozenset:
            out = set()
            for e in g.edges:
                if e.source == node_id:
                    out.update(("out", c, e.target) for c in e.categories)
                elif e.target == node_id and e.categories & self.attaching:
                    out.update(("in", c, e.source) for c in e.categories & self.attaching)
            return frozenset(out)

        settled = set()
        for node in frame.nodes:
            if node.id in before and node.id != self.player and node.id in old:
                if self.spec.categories[node.category].kind == "furniture" or \
                        relations(before, node.id) == relations(frame, node.id):
                    settled.add(node.id)
        previous = self.poses[-1][self.player]
        player_moved = previous.position != pins[self.player].position or previous.body != pins[self.player].body
        changed = True
        while changed:  # an instance stays only if everything it relates to stays
            changed = False
            for node_id in sorted(settled):
                if self.spec.categories[frame.node(node_id).category].kind == "furniture":
                    continue
                others = {other for _, _, other in relations(frame, node_id) if other != node_id}
                if any(o not in settled and not (o == self.player and not player_moved) for o in others):
                    settled.discard(node_id)
                    changed = True
        for node_id in settled:
            if node_id in present and node_id not in pins:
                pins[node_id] = old[node_id]
        return pins

    def _player_pose_for(self, frame: KeyframeDescription, action: Action, old: Mapping[str, Pose]) -> CharacterPose:
        """Where the player's character is in the new keyframe: where the player put it, the body turned to the
        furniture it stands at (against the nearest side, as ``on the side of`` asks, section 6.1.2), the head to
        what it acts on (within the neck's 90 degrees); with no furniture at hand, the body to the focus."""
        px, py, pz = self.player_pose.position
        body = self.player_pose.body
        spot = next((e.target for e in frame.edges if e.source == self.player and "on the side of" in e.categories),
                    None)
        focus = action.target if action.verb != "pick up" else action.item
        seated = any(e.source == self.player and "sit on" in e.categories for e in frame.edges)
        if seated:  # the body stays as it sits; only the head turns to what the player acts on
            spot = None
            focus = focus if focus in old else None
            if focus is None:
                return CharacterPose(self.player_pose.position, body, self.player_pose.head)
        if spot is not None and spot in old:
            nearest = _nearest_point((px, py), self.spec.categories[frame.node(spot).category], old[spot])
            if nearest is not None:
                body = math.atan2(nearest[1] - py, nearest[0] - px)
        elif focus is not None and focus in old and not seated:
            fx, fy, _ = old[focus].position
            if math.hypot(fx - px, fy - py) > 1e-6:
                body = math.atan2(fy - py, fx - px)
        head = 0.0
        if focus is not None and focus in old:
            fx, fy, _ = old[focus].position
            if math.hypot(fx - px, fy - py) > 1e-6:
                head = shortest_turn(body, math.atan2(fy - py, fx - px))
                head = max(-math.pi / 2, min(math.pi / 2, head))
        return CharacterPose(self.player_pose.position, body, head)

    def _solve(self, compiled, pinned: dict[str, Pose], iterations: int):
        seed = int(self.solver_rng.integers(2**31))
        result = instantiate(compiled, backend="anneal", stages=2, seed=seed, iterations=iterations,
                             pinned=pinned or None, label=self.label)
        return dict(result.snippet.poses[0]), result.satisfied, result.total


def _shape(category, pose: Pose):
    """A posed category's footprint as the constraint geometry's shape (:mod:`constraints.geometry`)."""
    return geo.pose_shape(geo.LocalShape.from_footprint(category.footprint), pose_row(pose)[None])


def _footprint_distance(point: tuple[float, float], category, pose: Pose) -> float:
    """Distance from ``point`` to a posed category's footprint (0 inside it)."""
    return float(geo.distance_xy(_shape(category, pose), np.array([point[0]]), np.array([point[1]]))[0])


def _nearest_point(point: tuple[float, float], category, pose: Pose) -> tuple[float, float] | None:
    """The point of a posed category's footprint boundary nearest to ``point``; ``None`` if inside it."""
    if _footprint_distance(point, category, pose) == 0:
        return None
    x, y = geo.nearest_xy(_shape(category, pose), np.array([point[0]]), np.array([point[1]]))
    return float(x[0]), float(y[0])


# -- what a page shows ------------------------------------------------------------------------------------------


def _pose_dict(pose: Pose) -> dict:
    x, y, z = (round(float(v), 4) for v in pose.position)
    out = {"x": x, "y": y, "z": z, "yaw": round(pose.yaw, 4)}
    if isinstance(pose, CharacterPose):
        out["head"] = round(pose.head, 4)
    return out


def _bands_dict(category) -> list[dict]:
    """A character's bands as the play page draws them from above: each band's footprint in the character's frame
    (the independent check's shapes, :mod:`app.check`), lowest first, the torso (:attr:`dsl.spec.Category.torso`)
    marked; empty for a category without bands."""
    torso = category.torso
    return [{**_shape_dict(b.footprint), "name": b.name, "torso": b is torso}
            for b in sorted(category.bands, key=lambda b: (b.low, b.high))]


def _footprint_dict(category) -> dict:
    return _shape_dict(category.footprint)


def _shape_dict(footprint) -> dict:
    if footprint.shape == "circle":
        return {"circle": round(footprint.radius, 4), "offset": [round(v, 4) for v in footprint.offset]}
    return {"polygon": [[round(a, 4), round(b, 4)] for a, b in footprint.polygon()]}


def session_state(session: Session, message: str = "") -> dict:
    """Plain JSON-ready data of the session now, for the play page: the venue (room, each category's kind and
    footprint in its own frame), the current keyframe description (real nodes marked, what changed), the
    poses to draw (the player's where it was moved to), the legal actions with their text, and the last
    step's timings and constraints met."""
    frame = session.keyframe
    categories = {}
    for node in frame.nodes:
        c = session.spec.categories[node.category]
        categories.setdefault(node.category, {"kind": c.kind, "footprint": _footprint_dict(c),
                                              "height": round(c.height, 4),
                                              **({"bands": _bands_dict(c)} if c.is_character else {})})
    last = session.steps[-1] if session.steps else None
    return {
        "label": session.label, "venue": session.spec.venue,
        "room": [float(v) for v in session.spec.room_size],
        **({"outline": [float(v) for corner in session.spec.room.outline() for v in corner]}
           if session.spec.room.shaped else {}),  # a room of its own outline: the page draws its polygon
        "player": session.player, "keyframe": len(session.keyframes),
        "categories": categories,
        "nodes": [{"id": n.id, "category": n.category, "kind": session.spec.categories[n.category].kind,
                   **({"real": True} if n.id in session.real else {})} for n in frame.nodes],
        "edges": [{"source": e.source, "target": e.target, "categories": sorted(e.categories)} for e in frame.edges],
        "poses": {node_id: _pose_dict(pose) for node_id, pose in session.view_poses().items()},
        "held": session.held(),
        "actions": [{"index": i, "text": a.text, **a.to_dict()} for i, a in enumerate(session.actions())],
        "history": keyframe_lines(session.keyframes),
        "last": None if last is None else {
            "action": last.action.text, "satisfied": last.satisfied, "total": last.total,
            "seconds": {k: round(v, 3) for k, v in last.seconds.items()}},
        "message": message,
    }
