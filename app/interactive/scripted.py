"""A scripted player for interactive sessions: what the tests and the benchmark play (section 7.3's evaluation).

The paper measures the mean GED of an interactive snippet to the closest training sequence (0.48 for a
21-keyframe "prepare cake"). Measuring that needs players; :class:`ScriptedPlayer` is a seeded one that
plays like someone who knows what the activity is for: at each keyframe it looks at every place it could
stand — a spot in front of each side of each piece of furniture it can reach without bumping into
anything — and every action it could take there, scores each action by how much it moves the task on
(serve before taking a product into a dish, before putting an ingredient into a pot, before starting a
cooker, before getting something, before picking up or putting down, before looking and talking, before
waiting), picks one with probability proportional to ``exp(score / temperature)``, walks there and acts.
It does not undo itself: an action it took in the last :data:`MEMORY` steps, picking up again an item it
put down there, or taking back what was served scores :data:`REPEAT_PENALTY` less. It never cheats: every
move and action goes through :meth:`Session.move` and :meth:`Session.step`, which refuse what a human
player could not do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.interactive.session import Action, IllegalAction, Session

SCORES = {"serve": 6.0, "take": 5.0, "put inside": 4.5, "cook": 3.5, "get": 3.0, "pick up": 2.0,
          "put": 1.0, "chop": 2.5, "look at": 0.0, "talk to": 0.5, "wait": -1.0}
STAND_OFF = 0.4  # metres from a furniture side where the player stands to use it
TEMPERATURE = 1.0
MEMORY = 4  # steps the player remembers what it did
REPEAT_PENALTY = 4.0


def score(action: Action, session: Session | None = None) -> float:
    """How much ``action`` moves a task on (see the module docstring). With the ``session``, a container (a
    dish) is only worth serving with something in it, and only worth getting when a product waits in the
    furniture that makes it (a soup in its pot)."""
    if action.verb == "put" and action.edge == "inside":
        return SCORES["put inside"]
    value = SCORES.get(action.verb, SCORES["cook"] if action.edge else 0.0)
    if session is None:
        return value
    frame = session.keyframe
    if action.verb == "serve" and "container" in session.category(action.item).roles and \
            not any(e.target == action.item and "inside" in e.categories for e in frame.edges):
        return SCORES["put"] - 1.0
    if action.verb == "get" and "container" in session.spec.categories[action.category].roles:
        waiting = any("inside" in e.categories and e.target in frame and session.category(e.target).kind == "furniture"
                      and frame.node(e.source).category in session.category(e.target).produces for e in frame.edges)
        return value if waiting else SCORES["put"]
    return value


@dataclass
class Choice:
    spot: tuple[float, float, float] | None  # where to walk first (x, y, body); None: stay
    action: Action


class ScriptedPlayer:
    """Plays ``session`` with its own seeded generator (see the module docstring)."""

    def __init__(self, session: Session, seed: int = 0, temperature: float = TEMPERATURE):
        self.session = session
        self.rng = np.random.default_rng(seed)
        self.temperature = temperature

    def spots(self) -> list[tuple[float, float, float]]:
        """Places in front of every side of every piece of furniture, facing it, that the player may move to."""
        session = self.session
        poses = session.view_poses()
        out = []
        for node in session.keyframe.nodes:
            category = session.spec.categories[node.category]
            if category.kind != "furniture":
                continue
            pose = poses[node.id]
            x, y, _ = pose.position
            yaw = pose.orientation
            if category.footprint.shape == "circle":
                half = (category.footprint.radius,) * 2
            else:
                poly = np.asarray(category.footprint.polygon())
                half = tuple((poly.max(0) - poly.min(0)) / 2)
            for side in range(4):
                angle = yaw + side * math.pi / 2
                reach = (half[0] if side % 2 == 0 else half[1]) + STAND_OFF
                sx, sy = x + reach * math.cos(angle), y + reach * math.sin(angle)
                out.append((sx, sy, angle + math.pi))
        return out

    def choices(self) -> list[Choice]:
        """Every (spot, action) the player could take now, walking first where needed."""
        session = self.session
        start = session.player_pose
        seen: set[Action] = set()
        out = [Choice(None, a) for a in session.actions()]
        seen.update(c.action for c in out)
        try:
            for spot in self.spots():
                try:
                    session.move(*spot)
                except IllegalAction:
                    continue
                for action in session.actions():
                    if action not in seen:
                        seen.add(action)
                        out.append(Choice(spot, action))
        finally:
            session.player_pose = start  # looking around is not moving
        return out

    def _score(self, action: Action) -> float:
        value = score(action, self.session)
        recent = self.session.actions_taken[-MEMORY:]
        put_down = {a.item for a in recent if a.verb in ("put", "serve")}
        if action in recent or (action.verb == "pick up" and action.item in put_down):
            value -= REPEAT_PENALTY
        if action.verb == "pick up":  # what was served is the customers'
            support = self.session.support_of(action.item)
            if support is not None and "serving" in self.session.category(support[1]).roles:
                value -= REPEAT_PENALTY
        return value

    def choose(self) -> Choice:
        choices = self.choices()
        scores = np.array([self._score(c.action) for c in choices]) / self.temperature
        p = np.exp(scores - scores.max())
        return choices[int(self.rng.choice(len(choices), p=p / p.sum()))]

    def play(self, steps: int) -> list:
        """Take ``steps`` actions; returns the session's steps."""
        for _ in range(steps):
            choice = self.choose()
            if choice.spot is not None:
                self.session.move(*choice.spot)
            self.session.step(choice.action)
        return self.session.steps
