"""``snippet data synthetic --venue V -o FILE``: simulated activities of the paper's labels, in the shipped venues.

A seeded, rule-based simulator: every sequence is a run of a small script over a stage whose state persists
between keyframes, written in the vocabulary of the venue's spec (``specs/*.yaml``: its node and edge
categories, nothing else). Every record is labelled source ``"synthetic"``. ``--venue`` is a spec's
``venue:`` value (``barber shop``), its file stem (``barber``) or ``all``; each label of the venue gets
``--sequences`` sequences (default 200), with ids ``synthetic/<stem>/<label>/<index>`` and splits from a
hash of the id (80/10/10). The same ``--seed`` gives the same file, byte for byte; sequence ``i`` of a label
depends only on the seed, the label and ``i`` (its own ``numpy`` generator), so a larger ``--sequences``
extends a dataset without changing its first sequences. Each chance is written where it is drawn
(``_chance(rng, p)``); the number of customers is uniform over one to four, the kitchen has one, two or three
chefs (20%, 60%, 20%).

The stage (:class:`Stage`)
--------------------------
- What persists: who is present, who sits on which seat (``sit on``; at a table also ``on the side of`` it),
  who stands where (``on the side of`` / ``next to``), who walks, where each item is (held: ``hold``; on a
  top surface: ``above``; worn: ``wear``; in a container: ``inside``) and whose it is (``belong``, item ->
  owner, while it lies on a surface; section 5.4's affiliation edge). An item has exactly one place, a person
  at most one seat.
- Every character has one posture status in every keyframe: ``sitting`` on a seat, ``walking`` when moving,
  else ``standing`` (the reception has no seats and no ``sitting``).
- What lasts one keyframe: looks (``look at``), conversations (``talk to``, both ways, or one way with the
  listener looking at the speaker), contacts (``in contact with``) and activity statuses (``eating``,
  ``pouring``, ``cutting``, ...). A character faces one thing per keyframe: at most one ``look at`` or
  ``talk to`` target (a script that asks for two is a bug and raises).
- People not busy with the script get background behaviour: pairs of them talk, others look at the one
  the scene is about or at their own things. Someone who leaves is absent from later keyframes, with
  what they hold; what they owned on a table stays and loses its ``belong`` edge.
- Consecutive keyframes with the same structure are dropped (section 5.4).

The scripts (one to four customers, members or guests in each)
-------------------------------------------------------------
restaurant, *take orders*
    Customers sit at one table reading menus (held, or on the table). A waiter or a waitress walks over
    (optional: a customer calls them, looking at and talking to them), stands at the table and takes the
    orders in a random order: talk both ways, the customer ``ordering``, sometimes a second keyframe with
    the customer looking at the menu. The menu goes down on the table or to the staff. Optional: a customer
    is not ready and is asked again at the end; a customer leaves before ordering. The staff leaves.
restaurant, *serve food*
    Plates come in trips of one or two, in a random serving order: the staff walks in holding them, stands
    at the table, talks to the customer, puts each plate down (``above`` the table, ``belong`` to its
    customer, both looking at it); served customers eat. Optional: glasses and a shared bread basket
    (``food``) on the table, customers drinking, the staff asking whether all is well, a customer calling
    the staff, a customer leaving early (their plate is then not brought, or stays behind).
restaurant, *serve wine*
    Glasses on the table belong to the customers; the staff brings the bottle (optional: a customer calls
    them over), offers it and pours (``pouring``, in contact with and looking at the glass; the customer
    sometimes holding it up) in a random order. Optional: a customer declines, and may call the staff back
    later; customers drink; the bottle is left on the table.
reception, *front desk reception*
    Customers arrive one after another (the next at a random step of the previous one's service) and queue
    (``waiting``, ``next to`` the one ahead; the first next to the one being served). At the desk:
    greeting, talk, a bag put on the desk (``belong`` to its customer), the receptionist ``writing`` with the
    documents, the documents handed over or signed on the desk, the bag taken back, the customer leaves.
    Optional: a waiter guides the first customer in and leaves; a queuing customer gives up and leaves;
    customers without a bag.
barber shop, *barber service*
    One barber chair in front of the mirror station; customers wait on waiting chairs or arrive during a
    service. Each service: the invitation, the customer in the chair looking at the mirror, the cape
    (``wear``), ``cutting`` with the scissors, then combing and applying gel in a random subset and order
    (sometimes cutting again), the tool in hand (``hold``) and the others on the counter (``above``), the
    barber reaching the customer (``in contact with``). The cape comes off, the customer leaves. Optional:
    talk through the mirror, a waiting customer leaving early, a late arrival.
presentation room, *presentation*
    Members sit on audience chairs; the presenter works at the lectern (laptop) and at the screen with the
    pointer in two to five segments in a random order. Optional: a late member walks in and sits, a member
    raises a hand and asks (the others turn), two members whisper, a member leaves early, applause at the
    end.

The kitchen (section 7.2's synthetic Overcooked recipes; one to three chefs)
------------------------------------------------------------------------------
Written in the graph style of the real Overcooked play (``snippet data overcooked``, the same spec): the
fixtures are present in every keyframe; a chef stands ``on the side of`` and ``look at`` the fixture it is at,
and is ``in contact with`` it in the keyframe it acts on it; ``hold`` for what it carries (one item per hand,
so at most two); ingredients and products ``inside`` an appliance or a dish, items ``above`` a counter, a
chopping board or the serving window (one item per counter or board, as in the game); ``standing`` or
``walking`` per chef, ``chopping`` on a chef while it chops the item on the board, ``cooking`` on an appliance
from the keyframe its last ingredient goes in until its product appears, ``ready`` on the product (and the
fried meat) while it waits there. A product appears inside the appliance in the keyframe its ingredients
vanish, an event of its own (taken out at the next one); a new item arrives held by the chef in contact with
its dispenser; a dish comes from the dish dispenser; serving puts the dish with the food on the serving
window, and both are gone in the last keyframe.

A recipe is a set of *routes*, one per item (take it at its dispenser, chop it, put it in the appliance,
...). Each route is cut into *segments* at counter stops (a carried item put on a spare counter and taken
up again later, chance 0.12 after a pick-up, at most two stops; the rest of the route goes to another chef
with chance 0.6) and each segment is given to a random chef (the division of work). One random order of all
segments that keeps each after what it needs (the batter after the four ingredients, ...) gives each chef
its work list, so some chef can always go on; at each keyframe one chef whose next action is possible acts
(others at the same moment with chance 0.3), an appliance finishes with chance 0.35 per keyframe (at once
when nobody can act), and the others stay where they are, turn to another chef (``look at``, often
``next to``), walk (sometimes ``on the side of`` the fixture they pass or reach) or wait at the fixture of
their next action; a third chef at one tile is still walking. Sometimes an ingredient was fetched before
the scene and lies on a counter; one or two spare counters stand about; the first counter is the island.

kitchen, *prepare cake* (Fig. 12: "get chocolate, chop honeycomb")
    Chocolate, honeycomb, flour and an egg go into the mixer; the honeycomb is chopped on the chopping board
    first (one or two keyframes). The four in the mixer mix (``cooking``) into batter, which a chef takes to
    the oven, where it bakes into a cake; a chef with a dish from the dish dispenser (often fetched while the
    cake bakes) takes the cake out into the dish and serves it. Optional: one chef brings two of chocolate,
    flour and egg in one trip, one in each hand (chance 0.25).
kitchen, *cook burger* (Fig. 11's "prepare burger", with meat, lettuce and a bun)
    A chef puts a dish from the dish dispenser on a counter; a bun and (chance 0.7) lettuce, chopped on a
    board, go into it; the meat is chopped and fried in the frying pan until ``ready``. A chef takes the filled
    dish to the pan: the meat, bun and lettuce become a burger inside the carried dish (the burger's cause is
    the chef carrying it: the evaluation's causality check), served at the window. With lettuce there is one
    chopping board or two (chance 0.4; with one, the second chopped item waits for the board).

Examples
--------
>>> sequences = simulate("restaurant", sequences=2, seed=7)
>>> sorted({s.snippet.label for s in sequences}), {s.snippet.source for s in sequences}
(['serve food', 'serve wine', 'take orders'], {'synthetic'})
>>> simulate("restaurant", sequences=2, seed=7) == sequences
True
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from generator.dataset import Sequence, drop_repeats, split_by_hash
from snippet.errors import UserError
from snippet.model import Edge, KeyframeDescription, Node, Snippet

SOURCE = "synthetic"
DEFAULT_SEQUENCES = 200  # per label

# A fact: (node, status) for a self edge or (source, interaction, target) for an interaction edge.
Fact = tuple[str, str] | tuple[str, str, str]


class Stage:
    """The state of one simulated scene; :meth:`shoot` turns it into the next keyframe description."""

    def __init__(self, rng: np.random.Generator, seated_status: bool = True):
        self.rng = rng
        self.cast: dict[str, str] = {}  # id -> category, in order of first appearance
        self.present: list[str] = []
        self.characters: set[str] = set()
        self.seat: dict[str, str] = {}  # person -> seat
        self.place: dict[str, tuple[str, str]] = {}  # person -> (edge category, target)
        self.moving: set[str] = set()
        self.location: dict[str, tuple[str, str]] = {}  # item -> ("above", surface) | ("hold" | "wear", person)
        self.owner: dict[str, str] = {}  # item -> person, while the item lies on a surface
        self.facts: list[Fact] = []
        self.busy: set[str] = set()  # characters the script has given something to do in this keyframe
        self.gaze: dict[str, str] = {}  # whom or what each character faces in this keyframe
        self.frames: list[KeyframeDescription] = []
        self.seated_status = seated_status

    # -- who is there ---------------------------------------------------------------------------------

    def enter(self, node_id: str, category: str, character: bool = False) -> str:
        if node_id in self.present:
            raise ValueError(f"{node_id!r} is already on stage")
        if self.cast.setdefault(node_id, category) != category:
            raise ValueError(f"{node_id!r} was a {self.cast[node_id]!r}")
        self.present.append(node_id)
        if character:
            self.characters.add(node_id)
        return node_id

    def leave(self, node_id: str):
        """``node_id`` leaves the scene with whatever it holds or wears or has inside it."""
        self.present.remove(node_id)
        self.seat.pop(node_id, None)
        self.place.pop(node_id, None)
        self.moving.discard(node_id)
        self.location.pop(node_id, None)
        self.owner.pop(node_id, None)
        for item, (how, where) in list(self.location.items()):
            if where == node_id and how in ("hold", "wear", "inside"):
                self.leave(item)
        for item, owner in list(self.owner.items()):
            if owner == node_id:
                del self.owner[item]
        for person, (_, target) in list(self.place.items()):
            if target == node_id:
                del self.place[person]

    def here(self, node_id: str) -> bool:
        return node_id in self.present

    # -- persistent state -----------------------------------------------------------------------------

    def sit(self, person: str, seat: str, at: str | None = None):
        self.seat[person] = seat
        self.moving.discard(person)
        if at is None:
            self.place.pop(person, None)
        else:
            self.place[person] = ("on the side of", at)

    def stand(self, person: str, edge: str | None = None, target: str | None = None):
        """Standing still; at ``target`` (``on the side of`` / ``next to`` it) when given."""
        self.seat.pop(person, None)
        self.moving.discard(person)
        if edge is None:
            self.place.pop(person, None)
        else:
            self.place[person] = (edge, target)

    def walk(self, person: str, beside: str | None = None):
        """Moving; ``next to`` ``beside`` when walking with someone."""
        self.seat.pop(person, None)
        self.moving.add(person)
        if beside is None:
            self.place.pop(person, None)
        else:
            self.place[person] = ("next to", beside)

    def put(self, item: str, surface: str, owner: str | None = None):
        self.location[item] = ("above", surface)
        if owner is None:
            self.owner.pop(item, None)
        else:
            self.owner[item] = owner

    def hold(self, person: str, item: str):
        self.location[item] = ("hold", person)
        self.owner.pop(item, None)

    def wear(self, person: str, item: str):
        self.location[item] = ("wear", person)
        self.owner.pop(item, None)

    def holder(self, item: str) -> str | None:
        how, who = self.location.get(item, (None, None))
        return who if how == "hold" else None

    def held_by(self, person: str) -> list[str]:
        return [item for item, (how, who) in self.location.items() if how == "hold" and who == person]

    # -- this keyframe only ---------------------------------------------------------------------------

    def _turn(self, u: str, v: str):
        """``u``'s head turns to ``v`` for this keyframe: one gaze per character (look at, talk to)."""
        if self.gaze.setdefault(u, v) != v:
            raise ValueError(f"{u!r} cannot face both {self.gaze[u]!r} and {v!r} in one keyframe")
        self.busy.add(u)

    def look(self, u: str, v: str):
        self._turn(u, v)
        self.facts.append((u, "look at", v))

    def glance(self, u: str, v: str):
        """``u`` looks at ``v`` unless already facing something in this keyframe."""
        if u not in self.gaze:
            self.look(u, v)

    def talk(self, a: str, b: str):
        self._turn(a, b)
        self._turn(b, a)
        self.facts += [(a, "talk to", b), (b, "talk to", a)]

    def say(self, a: str, b: str):
        """``a`` talks to ``b``, who only listens (looks)."""
        self._turn(a, b)
        self._turn(b, a)
        self.facts += [(a, "talk to", b), (b, "look at", a)]

    def do(self, u: str, status: str):
        self.facts.append((u, status))
        self.busy.add(u)

    def touch(self, u: str, v: str):
        self.facts.append((u, "in contact with", v))

    def near(self, u: str, v: str):
        self.facts.append((u, "next to", v))

    def free(self, people: Iterable[str]) -> list[str]:
        """The present ones among ``people`` the script has not kept busy in this keyframe."""
        return [p for p in people if self.here(p) and p not in self.busy]

    def chatter(self, people: Iterable[str], attention: str | None = None,
                own: Callable[[str], str | None] | None = None, talk: float = 0.35):
        """Background behaviour of the free ones among ``people``: some pairs talk, the others look at
        ``attention`` (the one the scene is about) or at their own thing, or just are there."""
        free = self.free(people)
        order = [free[i] for i in self.rng.permutation(len(free))]
        while order:
            a = order.pop()
            r = self.rng.random()
            if order and r < talk:
                self.talk(a, order.pop())
            elif attention not in (None, a) and self.here(attention) and r < talk + 0.35:
                self.look(a, attention)
            elif own is not None and own(a) is not None and r < 0.9:
                self.look(a, own(a))

    def shoot(self) -> KeyframeDescription:
        """The keyframe description of the current state plus this keyframe's facts, which are then cleared."""
        present = set(self.present)
        facts: list[Fact] = []
        for person in self.present:
            if person not in self.characters:
                continue
            if person in self.seat:
                facts.append((person, "sit on", self.seat[person]))
                if self.seated_status:
                    facts.append((person, "sitting"))
            else:
                facts.append((person, "walking" if person in self.moving else "standing"))
            if person in self.place:
                edge, target = self.place[person]
                facts.append((person, edge, target))
        for item, (how, where) in self.location.items():
            if item in present:
                facts.append((where, how, item) if how in ("hold", "wear") else (item, how, where))
        facts += [(item, "belong", owner) for item, owner in self.owner.items() if item in present]
        facts += self.facts
        edges = []
        for fact in facts:
            if len(fact) == 2:
                edges.append(Edge(fact[0], fact[0], frozenset({fact[1]})))
            else:
                edges.append(Edge(fact[0], fact[2], frozenset({fact[1]})))
        frame = KeyframeDescription(tuple(Node(i, self.cast[i]) for i in self.present), tuple(edges))
        self.frames.append(frame)
        self.facts = []
        self.busy = set()
        self.gaze = {}
        return frame

    def keyframes(self) -> tuple[KeyframeDescription, ...]:
        return drop_repeats(self.frames)


def _chance(rng: np.random.Generator, p: float) -> bool:
    return bool(rng.random() < p)


def _shuffled(rng: np.random.Generator, items: list) -> list:
    return [items[i] for i in rng.permutation(len(items))]


def _customers(rng: np.random.Generator) -> int:
    return int(rng.integers(1, 5))  # one to four, uniformly


# -- restaurant ---------------------------------------------------------------------------------------------


class Dining:
    """A table with one to four seated customers and one member of staff (a waiter or a waitress), not yet
    there. ``habits`` (set by a script) gives the customers their background behaviour before chatter."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.stage = stage = Stage(rng)
        stage.enter("table", "table")
        self.customers = []
        for i in range(1, _customers(rng) + 1):
            chair, customer = stage.enter(f"chair{i}", "chair"), stage.enter(f"customer{i}", "customer", True)
            stage.sit(customer, chair, at="table")
            self.customers.append(customer)
        self.staff = str(rng.choice(["waiter", "waitress"]))
        self.things: dict[str, str] = {}  # customer -> what they look at when idle
        self.habits: Callable[[], None] | None = None

    def own(self, customer: str) -> str | None:
        """What ``customer`` looks at when idle: their menu or glass, while it is in their hands or theirs."""
        thing = self.things.get(customer)
        if thing is None or not self.stage.here(thing):
            return None
        mine = self.stage.holder(thing) == customer or self.stage.owner.get(thing) == customer
        return thing if mine else None

    def background(self, attention: str | None = None):
        if self.habits is not None:
            self.habits()
        self.stage.chatter(self.customers, attention, self.own)

    def shoot(self, attention: str | None = None):
        self.background(attention)
        self.stage.shoot()

    def seated(self) -> list[str]:
        return [c for c in self.customers if self.stage.here(c) and c in self.stage.seat]

    def arrive(self, holding: Iterable[str] = (), category: str = "", call: float = 0.0) -> str | None:
        """The staff walks in (holding ``holding``), then stands at the table. Optional: a customer calls
        them over (talks to them while they walk). Returns the caller."""
        s = self.stage
        if not s.here(self.staff):
            s.enter(self.staff, self.staff, True)
        s.walk(self.staff)
        for item in holding:
            if not s.here(item):
                s.enter(item, category)
            s.hold(self.staff, item)
        caller = None
        if _chance(self.rng, call):
            caller = str(self.rng.choice(self.seated()))
            s.talk(caller, self.staff)
        else:
            s.look(self.staff, "table")
        self.shoot(attention=self.staff)
        s.stand(self.staff, "on the side of", "table")
        return caller

    def leave_early(self, customer: str):
        """``customer`` gets up (putting down what they hold) and walks out: one keyframe walking, then gone."""
        s = self.stage
        for item in s.held_by(customer):
            s.put(item, "table")
        s.walk(customer)
        s.busy.add(customer)
        if s.here(self.staff) and _chance(self.rng, 0.5):
            s.look(customer, self.staff)
        self.shoot(attention=customer)
        s.leave(customer)

    def depart(self):
        """The staff walks away; sometimes one more keyframe without them."""
        s = self.stage
        s.walk(self.staff)
        self.shoot()
        if _chance(self.rng, 0.5):
            s.leave(self.staff)
            self.shoot()


def take_orders(rng: np.random.Generator) -> Stage:
    scene = Dining(rng)
    s = scene.stage
    for i, customer in enumerate(scene.customers, 1):
        menu = s.enter(f"menu{i}", "menu")
        scene.things[customer] = menu
        if _chance(rng, 0.7):
            s.hold(customer, menu)
        else:
            s.put(menu, "table", customer)
        s.look(customer, menu)  # everybody reads
    s.shoot()
    caller = scene.arrive(call=0.4)
    queue = _shuffled(rng, scene.customers)
    if caller is not None:  # who called goes first
        queue.remove(caller)
        queue.insert(0, caller)
    quitter = queue[-1] if len(queue) >= 2 and _chance(rng, 0.2) else None
    not_ready = queue[0] if len(queue) >= 2 and _chance(rng, 0.3) else None
    asked = False
    collect = _chance(rng, 0.5)  # the staff takes the menus away
    while queue:
        customer = queue.pop(0)
        menu = scene.things[customer]
        if customer == quitter:
            scene.leave_early(customer)
            continue
        if customer == not_ready and not asked:
            asked = True
            s.say(customer, scene.staff)  # "a few more minutes, please": asked again at the end
            scene.shoot(attention=customer)
            queue.append(customer)
            continue
        s.talk(scene.staff, customer)
        s.do(customer, "ordering")
        scene.shoot(attention=customer)
        if _chance(rng, 0.35):  # reading the choice off the menu
            s.do(customer, "ordering")
            s.look(customer, menu)
            s.look(scene.staff, customer)
            scene.shoot(attention=customer)
        if collect:
            s.hold(scene.staff, menu)
        else:
            s.put(menu, "table", customer)
        if quitter in queue and _chance(rng, 0.5):
            queue.remove(quitter)
            queue.insert(0, quitter)  # leaves before the staff gets to them
    scene.depart()
    return s


def serve_food(rng: np.random.Generator) -> Stage:
    scene = Dining(rng)
    s = scene.stage
    glasses = {}
    if _chance(rng, 0.4):
        for i, customer in enumerate(scene.customers, 1):
            glasses[customer] = s.enter(f"glass{i}", "wine glass")
            s.put(glasses[customer], "table", customer)
    if _chance(rng, 0.3):
        s.put(s.enter("bread", "food"), "table")  # a shared basket: nobody's
    plates = {c: f"plate{i}" for i, c in enumerate(scene.customers, 1)}
    order = _shuffled(rng, scene.customers)
    quitter = str(rng.choice(scene.customers)) if len(scene.customers) >= 2 and _chance(rng, 0.25) else None
    trips: list[list[str]] = []
    while order:
        size = 2 if len(order) >= 2 and _chance(rng, 0.4) else 1
        trips.append(order[:size])
        order = order[size:]
    quit_before = int(rng.integers(1, len(trips) + 1))  # the trip before which the quitter goes
    served: list[str] = []

    def habits():
        for c in served:
            if not s.here(c) or c in s.busy:
                continue
            glass = glasses.get(c)
            if glass is not None and _chance(rng, 0.2):
                s.hold(c, glass)
                s.do(c, "drinking")
                s.look(c, glass)
                continue
            if glass is not None and s.holder(glass) == c:
                s.put(glass, "table", c)
            s.do(c, "eating")
            if _chance(rng, 0.75):
                s.look(c, plates[c])

    scene.habits = habits
    scene.shoot()
    for t, trip in enumerate(trips):
        if quitter is not None and t == quit_before and s.here(quitter):
            scene.leave_early(quitter)  # before their plate comes, or leaving it behind
        trip = [c for c in trip if s.here(c)]
        if not trip:
            continue
        scene.arrive(holding=[plates[c] for c in trip], category="plate")
        for c in trip:
            s.talk(scene.staff, c)
            scene.shoot(attention=scene.staff)
            s.put(plates[c], "table", c)
            s.look(scene.staff, plates[c])
            s.look(c, plates[c])
            scene.shoot(attention=scene.staff)
            served.append(c)
        if _chance(rng, 0.3):  # "is everything all right?"
            s.talk(scene.staff, str(rng.choice([c for c in served if s.here(c)])))
            scene.shoot(attention=scene.staff)
        s.walk(scene.staff)
        if _chance(rng, 0.25):  # a customer calls the staff back for something
            caller = str(rng.choice([c for c in served if s.here(c)]))
            s.talk(caller, scene.staff)
            scene.shoot(attention=scene.staff)
            s.stand(scene.staff, "on the side of", "table")
            s.talk(scene.staff, caller)
            scene.shoot(attention=scene.staff)
            s.walk(scene.staff)
        scene.shoot()
        s.leave(scene.staff)
    scene.shoot()
    return s


def serve_wine(rng: np.random.Generator) -> Stage:
    scene = Dining(rng)
    s = scene.stage
    glasses = {c: s.enter(f"glass{i}", "wine glass") for i, c in enumerate(scene.customers, 1)}
    for c, glass in glasses.items():
        s.put(glass, "table", c)
        scene.things[c] = glass
    drinkers: list[str] = []

    def habits():
        for c in drinkers:
            if not s.here(c) or c in s.busy:
                continue
            if _chance(rng, 0.6):
                s.hold(c, glasses[c])
                s.do(c, "drinking")
            elif s.holder(glasses[c]) == c:
                s.put(glasses[c], "table", c)

    scene.habits = habits
    scene.shoot()
    scene.arrive(holding=["bottle"], category="bottle", call=0.15)
    s.talk(scene.staff, str(rng.choice(scene.customers)))  # offering the wine
    scene.shoot(attention=scene.staff)
    order = _shuffled(rng, scene.customers)
    declined = [c for c in order if len(order) > 1 and _chance(rng, 0.2)][: len(order) - 1]

    def pour(c: str):
        glass = glasses[c]
        if s.holder(glass) != c and _chance(rng, 0.3):
            s.hold(c, glass)  # holds the glass up
        s.do(scene.staff, "pouring")
        s.touch(scene.staff, glass)
        s.look(scene.staff, glass)
        s.look(c, glass)
        scene.shoot(attention=scene.staff)
        drinkers.append(c)

    for c in order:
        if c in declined:
            s.talk(scene.staff, c)  # "not for me, thank you"
            scene.shoot(attention=scene.staff)
        else:
            pour(c)
    if declined and _chance(rng, 0.5):  # one changes their mind and calls the staff back
        c = declined[0]
        s.walk(scene.staff)
        s.talk(c, scene.staff)
        scene.shoot(attention=scene.staff)
        s.stand(scene.staff, "on the side of", "table")
        pour(c)
    if _chance(rng, 0.3):
        s.put("bottle", "table")  # leaves the bottle on the table
        s.look(scene.staff, "bottle")
        scene.shoot()
    scene.depart()
    return s


# -- front desk reception ---------------------------------------------------------------------------------


def front_desk_reception(rng: np.random.Generator) -> Stage:
    s = Stage(rng, seated_status=False)  # nobody sits; the spec has no `sitting`
    s.enter("desk", "desk")
    s.enter("receptionist", "receptionist", True)
    s.stand("receptionist", "on the side of", "desk")
    customers = [f"customer{i}" for i in range(1, _customers(rng) + 1)]
    bags = {c: f"bag{i}" for i, c in enumerate(customers, 1) if _chance(rng, 0.6)}
    documents = {c: f"documents{i}" for i, c in enumerate(customers, 1)}
    guided = customers[0] if _chance(rng, 0.5) else None
    quitter = str(rng.choice(customers[1:])) if len(customers) >= 2 and _chance(rng, 0.3) else None
    outside = list(customers)
    waiting: list[str] = []  # the queue, first in front
    arriving: set[str] = set()  # walking in during this keyframe
    serving = ""

    def arrive(c: str):
        s.enter(c, "customer", True)
        if c in bags:
            s.hold(c, s.enter(bags[c], "bag"))
        s.walk(c)
        if c == guided:
            s.enter("waiter", "waiter", True)
            s.walk("waiter", beside=c)
            s.talk("waiter", c)
        elif _chance(rng, 0.5):
            s.look(c, "receptionist")
        waiting.append(c)
        arriving.add(c)

    def shoot():
        for k, c in enumerate(waiting):  # the queue: each next to the one ahead, the first next to the desk's
            if c in arriving:
                continue
            ahead = waiting[k - 1] if k else serving
            s.stand(c, "next to", ahead if s.here(ahead) else "desk")
            if c not in s.busy:
                s.do(c, "waiting")
                if _chance(rng, 0.4):
                    s.look(c, "receptionist")
        s.shoot()
        arriving.clear()

    s.put(s.enter(documents[customers[0]], "documents"), "desk")
    s.look("receptionist", documents[customers[0]])
    shoot()
    while outside or waiting:
        if not waiting:
            arrive(outside.pop(0))
            shoot()
        serving = waiting.pop(0)
        s.stand(serving, "on the side of", "desk")
        if serving == guided:  # the waiter introduces the customer, then leaves
            s.stand("waiter", "on the side of", "desk")
            s.talk("waiter", "receptionist")
            s.look(serving, "receptionist")
            s.do("receptionist", "greeting")
            shoot()
            s.walk("waiter")
        docs = documents[serving]
        if not s.here(docs):
            s.put(s.enter(docs, "documents"), "desk")
        script = ["greet", "talk"]
        if serving in bags:
            script.insert(int(rng.integers(1, 3)), "bag down")
        script += ["write"] * int(rng.integers(1, 3))
        script.append(str(rng.choice(["hand over", "sign"])))
        if serving in bags:
            script.append("bag up")
        script.append("leave")
        next_arrives = int(rng.integers(0, len(script)))  # the next customer walks in during this service
        for k, act in enumerate(script):
            if k == next_arrives and outside:
                arrive(outside.pop(0))
            if act == "greet":
                s.do("receptionist", "greeting")
                s.talk("receptionist", serving)
            elif act == "talk":
                s.talk(serving, "receptionist")
            elif act == "bag down":
                s.put(bags[serving], "desk", serving)
                s.look(serving, bags[serving])
            elif act == "write":
                s.hold("receptionist", docs)
                s.do("receptionist", "writing")
                s.look("receptionist", docs)
                s.do(serving, "waiting")
                s.look(serving, "receptionist")
            elif act == "hand over":
                s.hold(serving, docs)
                if _chance(rng, 0.5):
                    s.say("receptionist", serving)
                else:
                    s.look(serving, docs)
                    s.look("receptionist", serving)
            elif act == "sign":
                s.put(docs, "desk", serving)
                s.do(serving, "writing")
                s.look(serving, docs)
                s.look("receptionist", serving)
            elif act == "bag up":
                s.hold(serving, bags[serving])
                if _chance(rng, 0.5):
                    s.talk(serving, "receptionist")
            else:  # leave
                if s.holder(docs) == "receptionist":
                    s.put(docs, "desk")
                s.walk(serving)
                if waiting and waiting[0] not in arriving:
                    s.look("receptionist", waiting[0])
            gives_up = None
            if quitter in waiting and quitter not in arriving and _chance(rng, 0.3):
                gives_up, quitter = quitter, None
                waiting.remove(gives_up)
                s.walk(gives_up)
            shoot()
            if gives_up is not None:
                s.leave(gives_up)
            if s.here("waiter") and "waiter" in s.moving:
                s.leave("waiter")
        s.leave(serving)
    s.look("receptionist", "desk")
    shoot()
    return s


# -- barber shop -----------------------------------------------------------------------------------------


TOOL = {"cutting": "scissors", "combing": "comb", "applying gel": "gel"}


def barber_service(rng: np.random.Generator) -> Stage:
    s = Stage(rng)
    s.enter("barber_chair", "barber chair")
    s.enter("mirror", "mirror")
    s.enter("barber", "barber", True)
    s.stand("barber", "on the side of", "barber_chair")
    for tool in ("scissors", "comb", "gel", "cape"):
        s.put(s.enter(tool, tool), "mirror")
    customers = [f"customer{i}" for i in range(1, _customers(rng) + 1)]
    seats: dict[str, str] = {}
    outside = list(customers)
    waiting: list[str] = []
    arriving: set[str] = set()

    def take_a_seat(c: str):
        chair = seats.setdefault(c, f"waiting_chair{len(seats) + 1}")
        if not s.here(chair):
            s.enter(chair, "waiting chair")
        s.sit(c, chair)

    for c in customers[: int(rng.integers(1, len(customers) + 1))]:  # already waiting when the scene opens
        outside.remove(c)
        s.enter(c, "customer", True)
        take_a_seat(c)
        waiting.append(c)
    quitter = str(rng.choice(customers[1:])) if len(customers) >= 2 and _chance(rng, 0.3) else None

    def arrive():
        c = outside.pop(0)
        s.enter(c, "customer", True)
        s.walk(c)
        s.look(c, "barber")
        waiting.append(c)
        arriving.add(c)

    def shoot(attention: str | None = None):
        for c in waiting:
            if c in s.moving and c not in arriving:  # walked in last keyframe: takes a waiting chair
                take_a_seat(c)
            if c not in s.busy and c not in arriving:
                s.do(c, "waiting")
        s.chatter(waiting, attention=attention)
        s.shoot()
        arriving.clear()

    def hold_only(tool: str | None):
        for other in TOOL.values():
            if s.holder(other) == "barber" and other != tool:
                s.put(other, "mirror")
        if tool is not None:
            s.hold("barber", tool)

    def in_the_chair(c: str):
        s.near(c, "mirror")
        s.touch("barber", c)

    shoot()
    while waiting or outside:
        if not waiting:
            arrive()
            shoot()
        c = waiting.pop(0)
        s.talk("barber", c)  # "next, please"
        shoot(attention=c)
        s.walk(c)
        s.look(c, "barber_chair")
        shoot(attention=c)
        s.sit(c, "barber_chair")
        s.hold("barber", "cape")
        s.look(c, "mirror")
        in_the_chair(c)
        shoot(attention=c)
        s.wear(c, "cape")
        steps = ["cutting"] + [x for x in _shuffled(rng, ["combing", "applying gel"]) if _chance(rng, 0.6)]
        if "combing" in steps and _chance(rng, 0.3):
            steps.append("cutting")  # a last trim after combing
        next_arrives = int(rng.integers(0, len(steps) + 2))
        for k, step in enumerate(steps):
            if k == next_arrives and outside:
                arrive()
            gives_up = None
            if quitter in waiting and quitter not in arriving and _chance(rng, 0.3):
                gives_up, quitter = quitter, None
                waiting.remove(gives_up)
                s.walk(gives_up)
            hold_only(TOOL[step])
            s.do("barber", step)
            in_the_chair(c)
            if _chance(rng, 0.3):  # small talk through the mirror
                s.talk("barber", c)
            else:
                s.look("barber", c)
                s.look(c, "mirror")
            shoot(attention=c)
            if gives_up is not None:
                s.leave(gives_up)
        hold_only(None)  # the cape comes off; the customer gets up and goes
        s.hold("barber", "cape")
        in_the_chair(c)
        if _chance(rng, 0.5):
            s.talk(c, "barber")
        else:
            s.look(c, "mirror")
        shoot()
        s.put("cape", "mirror")
        s.walk(c)
        shoot()
        s.leave(c)
    s.look("barber", "mirror")
    shoot()
    return s


# -- presentation room -------------------------------------------------------------------------------------


def presentation(rng: np.random.Generator) -> Stage:
    s = Stage(rng)
    s.enter("screen", "screen")
    s.enter("lectern", "lectern")
    s.put(s.enter("laptop", "laptop"), "lectern")
    s.put(s.enter("pointer", "pointer"), "lectern")
    s.enter("presenter", "presenter", True)
    s.stand("presenter", "on the side of", "lectern")
    members = [f"member{i}" for i in range(1, _customers(rng) + 1)]
    chairs = {m: s.enter(f"chair{i}", "audience chair") for i, m in enumerate(members, 1)}
    late = str(rng.choice(members)) if len(members) >= 2 and _chance(rng, 0.3) else None
    for m in members:
        if m != late:
            s.enter(m, "audience member", True)
            s.sit(m, chairs[m])
    leaver = None
    if len(members) >= 2 and _chance(rng, 0.25):
        leaver = str(rng.choice([m for m in members if m != late]))
    segments = [str(x) for x in rng.choice(["lectern", "screen", "address"], size=int(rng.integers(2, 6)))]
    segments[0] = "lectern" if _chance(rng, 0.7) else segments[0]  # most talks open at the lectern
    questions = {int(k) for k in rng.choice(len(segments), size=int(rng.integers(0, 3)))}
    whisper_at = int(rng.integers(0, len(segments))) if len(members) >= 2 and _chance(rng, 0.3) else -1
    late_at = int(rng.integers(0, len(segments))) if late is not None else -1
    leave_at = int(rng.integers(1, len(segments))) if leaver is not None else -1

    def seated() -> list[str]:
        return [m for m in members if s.here(m) and m in s.seat]

    def audience(focus: str | None = None):
        for m in s.free(members):
            s.look(m, focus or ("screen" if _chance(rng, 0.7) else "presenter"))

    def pointer_back():
        if s.holder("pointer") == "presenter":
            s.put("pointer", "lectern")

    for k, segment in enumerate(segments):
        if late is not None and s.here(late) and late in s.moving:
            s.sit(late, chairs[late])
        if leaver is not None and s.here(leaver) and leaver in s.moving:
            s.leave(leaver)
        if k == late_at:  # walks in during the talk
            s.enter(late, "audience member", True)
            s.walk(late)
            s.look(late, chairs[late])
            if _chance(rng, 0.4):
                s.look("presenter", late)  # glances at the door; the segment's own gaze gives way
        if k == leave_at and s.here(leaver):  # gets up and leaves
            s.walk(leaver)
            s.look(leaver, "presenter")
        if k == whisper_at and len(s.free(seated())) >= 2:
            a, b = (str(x) for x in rng.choice(s.free(seated()), size=2, replace=False))
            s.talk(a, b)
        if segment == "lectern":
            pointer_back()
            s.stand("presenter", "on the side of", "lectern")
            s.do("presenter", "presenting")
            s.glance("presenter", "laptop" if _chance(rng, 0.6) else "screen")
            if _chance(rng, 0.3):
                s.touch("presenter", "laptop")
            audience()
        elif segment == "screen":
            s.hold("presenter", "pointer")
            s.stand("presenter", "next to", "screen")
            s.do("presenter", "pointing")
            s.glance("presenter", "screen")
            audience("screen")
        else:  # addressing one member
            s.do("presenter", "presenting")
            listeners = s.free(seated())
            if listeners and "presenter" not in s.gaze:
                s.say("presenter", str(rng.choice(listeners)))
            audience("presenter")
        s.shoot()
        if k in questions and seated():
            asker = str(rng.choice(seated()))
            s.do(asker, "raising hand")
            s.look("presenter", asker)
            audience(asker)
            s.shoot()
            s.talk("presenter", asker)
            audience(asker)
            s.shoot()
    if leaver is not None and s.here(leaver) and leaver in s.moving:
        s.leave(leaver)
    if late is not None and s.here(late) and late in s.moving:
        s.sit(late, chairs[late])
    pointer_back()
    s.stand("presenter", "on the side of", "lectern")
    present = [m for m in members if s.here(m)]
    if _chance(rng, 0.8):  # applause
        for m in present:
            s.do(m, "clapping")
            s.look(m, "presenter")
        s.look("presenter", str(rng.choice(present)))
    else:
        s.look("presenter", "laptop")
        audience("presenter")
    s.shoot()
    return s


# -- kitchen ------------------------------------------------------------------------------------------------

APPLIANCES = ("mixer", "oven", "frying pan")  # what is put on them goes inside; on other fixtures, above
DETOUR = 0.12  # the chance of a stop at a counter after each pick-up of a route
CHEF_COUNTS = ((1, 0.2), (2, 0.6), (3, 0.2))


@dataclass
class Op:
    """One action of a chef at a fixture: ``take`` an item (from a dispenser, a surface or, once it is ready,
    an appliance), ``put`` the held item (above a counter or board, inside an appliance), ``chop`` the item on
    the board, ``fill`` the held item into the dish ``into`` lying on the counter, ``plate`` (the held dish
    takes the appliance's ready product; ``makes`` names a product assembled from everything in the dish) or
    ``serve`` (the held dish goes on the serving window)."""

    verb: str
    item: str  # the item taken, put, chopped or filled in; for plate and serve the dish
    fixture: str
    into: str = ""  # fill: the dish
    needs: tuple[str, ...] = ()  # take: items that must be inside ``item`` first (a dish being filled)
    makes: str = ""  # plate: the assembled product


@dataclass
class Segment:
    """Ops one chef does in a row; ``after``: the segments that come before it in every order."""

    ops: list[Op]
    after: set[int] = field(default_factory=set)
    chef: str = ""


class Kitchen:
    """A kitchen over a :class:`Stage`: its fixtures (present in every keyframe, as in the real data), one to
    three chefs, what each appliance turns which ingredients into, what cooks and what is ready."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.stage = Stage(rng)
        self.numbers: dict[str, int] = {}
        self.kinds: dict[str, str] = {}  # id -> category, for every fixture and item of the plan
        self.furniture: list[str] = []
        self.leftovers: dict[str, str] = {}  # item -> counter it lies on when the scene opens
        count = int(rng.choice([n for n, _ in CHEF_COUNTS], p=[p for _, p in CHEF_COUNTS]))
        self.chefs = [f"chef{i}" for i in range(1, count + 1)]
        self.recipes: dict[str, tuple[tuple[str, ...], str]] = {}  # appliance -> (ingredients, product)
        self.cooking: set[str] = set()
        self.ready: set[str] = set()
        self.fresh: set[str] = set()  # made in this keyframe: its appearance is an event of its own
        self.acting: set[str] = set()  # chefs who act in this keyframe
        self.served: list[str] = []  # dishes put on the serving window in this keyframe

    # -- what there is ----------------------------------------------------------------------------------

    def new(self, category: str) -> str:
        """A fresh id, numbered per category in the real data's style (``chopping_board1``)."""
        self.numbers[category] = self.numbers.get(category, 0) + 1
        node_id = f"{category.replace(' ', '_')}{self.numbers[category]}"
        self.kinds[node_id] = category
        return node_id

    def fixture(self, category: str) -> str:
        node_id = self.new(category)
        self.furniture.append(node_id)
        return node_id

    def open(self):
        """The scene as the first keyframe finds it: chefs standing at fixtures, leftovers on counters."""
        s = self.stage
        for chef in self.chefs:
            s.enter(chef, "chef", True)
        for fixture in _shuffled(self.rng, self.furniture):
            s.enter(fixture, self.kinds[fixture])
        for item, counter in self.leftovers.items():
            s.put(s.enter(item, self.kinds[item]), counter)
        for chef in self.chefs:
            s.stand(chef, "on the side of", str(self.rng.choice(self.furniture)))

    def contents(self, place: str) -> list[str]:
        """The present items above or inside ``place``."""
        s = self.stage
        return [i for i, (how, where) in s.location.items()
                if where == place and how in ("above", "inside") and s.here(i)]

    # -- the recipe's physics ------------------------------------------------------------------------------

    def possible(self, chef: str, op: Op) -> bool:
        """Whether ``chef`` can do ``op`` now (what it needs is where it must be)."""
        s = self.stage
        kind = self.kinds[op.fixture]
        if op.verb == "take":
            if len(s.held_by(chef)) >= 2:  # one item in each hand
                return False
            if not s.here(op.item):
                return kind.endswith("dispenser")  # a product does not exist before it is made
            at_fixture = s.location.get(op.item, ("", ""))[1] == op.fixture
            done = kind not in APPLIANCES or op.item in self.ready - self.fresh
            return at_fixture and done and all(s.location.get(i) == ("inside", op.item) for i in op.needs)
        if op.verb == "put":
            if kind in APPLIANCES:
                return kind == "mixer" or not self.contents(op.fixture)
            return not self.contents(op.fixture)  # one item per counter or board, as in the game
        if op.verb == "fill":
            return s.location.get(op.into) == ("above", op.fixture)
        if op.verb == "plate":
            return any(i in self.ready - self.fresh for i in self.contents(op.fixture))
        return True  # chop, serve

    def act(self, chef: str, op: Op):
        """``chef`` stands at the side of the fixture facing it, reaches it, and does ``op``."""
        s = self.stage
        self.acting.add(chef)
        s.stand(chef, "on the side of", op.fixture)
        s.look(chef, op.fixture)
        s.touch(chef, op.fixture)
        if op.verb == "take":
            if not s.here(op.item):  # a dispenser gives a new one
                s.enter(op.item, self.kinds[op.item])
            self.ready.discard(op.item)
            s.hold(chef, op.item)
        elif op.verb == "put":
            if self.kinds[op.fixture] in APPLIANCES:
                s.location[op.item] = ("inside", op.fixture)
                ingredients, _ = self.recipes[op.fixture]
                if all(s.here(i) and s.location[i] == ("inside", op.fixture) for i in ingredients):
                    self.cooking.add(op.fixture)  # the last ingredient starts it, as the third onion a pot
            else:
                s.put(op.item, op.fixture)
        elif op.verb == "chop":
            s.do(chef, "chopping")
        elif op.verb == "fill":
            s.location[op.item] = ("inside", op.into)
        elif op.verb == "plate":
            product = next(i for i in self.contents(op.fixture) if i in self.ready)
            self.ready.discard(product)
            if op.makes:  # everything in the dish and the product become one dish (the burger)
                for part in [*self.contents(op.item), product]:
                    s.leave(part)
                product = s.enter(op.makes, self.kinds[op.makes])
            s.location[product] = ("inside", op.item)
        else:  # serve
            s.put(op.item, op.fixture)
            self.served.append(op.item)

    def finish(self, appliance: str):
        """The appliance is done: its ingredients become the product, inside it and ready."""
        s = self.stage
        self.cooking.discard(appliance)
        ingredients, product = self.recipes[appliance]
        for item in ingredients:
            if item != product:
                s.leave(item)
        if not s.here(product):
            s.location[s.enter(product, self.kinds[product])] = ("inside", appliance)
        self.ready.add(product)
        self.fresh.add(product)

    # -- the chefs not acting in a keyframe --------------------------------------------------------------

    def background(self, chef: str, op: Op | None):
        """Where a chef who does not act this keyframe is: still where they were, turned to another chef,
        on the way to their next fixture (walking) or waiting at it."""
        s, rng = self.stage, self.rng
        others = [c for c in self.chefs if c != chef]
        here = s.place.get(chef, (None, None))[1]
        r = rng.random()
        if others and r < 0.12:  # turns to a partner (in the real data, away from any fixture)
            other = str(rng.choice(others))
            s.stand(chef)
            s.look(chef, other)
            if _chance(rng, 0.6):
                s.near(chef, other)
        elif r < 0.5 and here is not None:  # stays
            s.stand(chef, "on the side of", here)
        else:
            target = op.fixture if op is not None else str(rng.choice(self.furniture))
            if r < (0.75 if op is not None else 0.85):
                s.stand(chef, "on the side of", target)  # there, waiting for the next action
            else:
                s.walk(chef)
                if _chance(rng, 0.5):  # passing by or arriving, as the real data's walking chefs
                    s.place[chef] = ("on the side of", target)

    def shoot(self):
        s = self.stage
        at: dict[str, list[str]] = {}
        for chef in sorted(self.chefs, key=lambda c: c not in self.acting):
            if chef in s.place:
                at.setdefault(s.place[chef][1], []).append(chef)
        for chefs in at.values():
            for chef in chefs[2:]:  # a tile has room for two chefs: a third one is still on the way
                s.walk(chef)
        first_at: dict[str, str] = {}
        for chef in self.chefs:
            if chef in s.place:
                fixture = s.place[chef][1]
                if chef not in s.gaze:
                    s.look(chef, fixture)  # a chef faces the fixture it stands at
                if fixture in first_at:  # two chefs at one tile's sides are neighbours
                    s.near(chef, first_at[fixture])
                first_at.setdefault(fixture, chef)
        s.facts += [(a, "cooking") for a in sorted(self.cooking)]
        s.facts += [(i, "ready") for i in sorted(self.ready) if s.here(i)]
        s.shoot()
        self.acting = set()

    # -- running a plan ------------------------------------------------------------------------------------

    def run(self, segments: list[Segment]) -> Stage:
        """Every chef works through its segments in one random order of them all that keeps each segment
        after what it needs (so some chef can always go on); a keyframe per event, ending with the served
        dish gone from the window."""
        rng = self.rng
        order: list[int] = []
        while len(order) < len(segments):
            free = [i for i in range(len(segments)) if i not in order and segments[i].after <= set(order)]
            order.append(free[int(rng.integers(len(free)))])
        todo = {chef: [op for i in order if segments[i].chef == chef for op in segments[i].ops]
                for chef in self.chefs}
        self.open()
        while True:
            self.fresh.clear()
            can = [c for c in self.chefs if todo[c] and self.possible(c, todo[c][0])]
            finished = [a for a in sorted(self.cooking) if not can or _chance(rng, 0.35)]
            for appliance in finished:  # done at some event, or at once when nobody can act
                self.finish(appliance)
            can = [c for c in self.chefs if todo[c] and self.possible(c, todo[c][0])]
            acting: list[str] = []
            for chef in _shuffled(rng, can):  # one acts; others at the same moment now and then
                if (not acting or _chance(rng, 0.3)) and todo[chef][0].fixture not in \
                        {todo[a][0].fixture for a in acting}:
                    acting.append(chef)
            if not acting and not finished:  # the order of segments rules this out: a bug
                raise RuntimeError(f"the kitchen script is stuck: {todo}")
            for chef in acting:
                self.act(chef, todo[chef].pop(0))
            for chef in self.chefs:
                if chef not in acting:
                    self.background(chef, todo[chef][0] if todo[chef] else None)
            self.shoot()
            if self.served:
                break
        for dish in self.served:  # the served dish and what is in it are gone
            self.stage.leave(dish)
        for chef in self.chefs:
            self.background(chef, None)
        self.shoot()
        return self.stage


class Plan:
    """The segments of a recipe: each item's route (its ops in order) cut into segments at counter stops,
    each segment given to a chef; ``require`` orders the segments of two ops."""

    def __init__(self, kitchen: Kitchen, detours: int = 2):
        self.kitchen = kitchen
        self.segments: list[Segment] = []
        self.segment_of: dict[int, int] = {}  # id(op) -> segment index
        self.detours = detours  # counter stops left

    def route(self, ops: list[Op], cut: Iterable[int] = (), stops: bool = True) -> list[Op]:
        """Add one route, cut into segments before the ops at ``cut`` and at counter stops (a pick-up
        followed by a put on a spare counter and a later pick-up there), each segment by a random chef."""
        k, rng = self.kitchen, self.kitchen.rng
        cut = set(cut)
        pieces: list[list[Op]] = [[]]
        for n, op in enumerate(ops):
            if n in cut and pieces[-1]:
                pieces.append([])
            pieces[-1].append(op)
            last = n == len(ops) - 1
            if stops and not last and op.verb in ("take", "plate") and self.detours and _chance(rng, DETOUR):
                self.detours -= 1
                counter = k.fixture("counter")
                carried = op.item
                pieces[-1].append(Op("put", carried, counter))
                pieces.append([Op("take", carried, counter)])
        chef = str(rng.choice(k.chefs))
        previous = None
        for piece in pieces:
            if previous is not None and len(k.chefs) > 1 and _chance(rng, 0.6):  # handed over on the counter
                chef = str(rng.choice([c for c in k.chefs if c != chef]))
            index = len(self.segments)
            self.segments.append(Segment(piece, set() if previous is None else {previous}, chef))
            for op in piece:
                self.segment_of[id(op)] = index
            previous = index
        return [op for piece in pieces for op in piece]

    def require(self, later: Op, earlier: Op):
        i, j = self.segment_of[id(later)], self.segment_of[id(earlier)]
        if i != j:
            self.segments[i].after.add(j)


def _fetch(k: Kitchen, item: str, chopped: bool, board: str) -> list[Op]:
    """Taking a raw ingredient (from its dispenser, or the counter it was left on) and, when the recipe
    chops it, chopping it on the board (one or two keyframes) and taking it up again."""
    dispenser = k.fixture(f"{k.kinds[item]} dispenser")  # in the kitchen even when a leftover is used
    source = k.leftovers.get(item, dispenser)
    ops = [Op("take", item, source)]
    if chopped:
        ops += [Op("put", item, board)] + [Op("chop", item, board)] * int(k.rng.integers(1, 3))
        ops.append(Op("take", item, board))
    return ops


def _leftover(k: Kitchen, items: list[str], p: float = 0.2):
    """Sometimes one raw ingredient was fetched before the scene and lies on a counter."""
    if _chance(k.rng, p):
        k.leftovers[str(k.rng.choice(items))] = k.fixture("counter")


def prepare_cake(rng: np.random.Generator) -> Stage:
    k = Kitchen(rng)
    plan = Plan(k)
    mixer, oven, board = k.fixture("mixer"), k.fixture("oven"), k.fixture("chopping board")
    window, dishes = k.fixture("serving window"), k.fixture("dish dispenser")
    ingredients = [k.new(name) for name in ("chocolate", "honeycomb", "flour", "egg")]
    batter, cake, dish = k.new("batter"), k.new("cake"), k.new("dish")
    k.recipes[mixer] = (tuple(ingredients), batter)
    k.recipes[oven] = ((batter,), cake)
    _leftover(k, ingredients)
    routes = {item: _fetch(k, item, k.kinds[item] == "honeycomb", board) + [Op("put", item, mixer)]
              for item in ingredients}
    simple = [i for i in ingredients if len(routes[i]) == 2 and i not in k.leftovers]
    into_mixer = [route[-1] for route in routes.values()]
    if len(simple) >= 2 and _chance(rng, 0.25):  # one chef brings two in one trip, one in each hand
        a, b = (str(x) for x in rng.choice(simple, size=2, replace=False))
        (take_a, put_a), (take_b, put_b) = routes.pop(a), routes.pop(b)
        plan.route([take_a, take_b, *_shuffled(rng, [put_a, put_b])], stops=False)
    for item in _shuffled(rng, list(routes)):
        plan.route(routes[item])
    take_batter, put_batter = Op("take", batter, mixer), Op("put", batter, oven)
    plan.route([take_batter, put_batter])
    for op in into_mixer:
        plan.require(take_batter, op)
    plate = Op("plate", dish, oven)
    plan.route([Op("take", dish, dishes), plate, Op("serve", dish, window)])
    plan.require(plate, put_batter)
    for _ in range(int(rng.integers(0, 2))):  # a spare counter or none
        k.fixture("counter")
    if "counter" not in k.numbers:
        k.fixture("counter")  # the island in the middle of the room (the spec's centre)
    return k.run(plan.segments)


def cook_burger(rng: np.random.Generator) -> Stage:
    k = Kitchen(rng)
    plan = Plan(k)
    with_lettuce = _chance(rng, 0.7)
    pan = k.fixture("frying pan")
    boards = [k.fixture("chopping board") for _ in range(2 if with_lettuce and _chance(rng, 0.4) else 1)]
    window, dishes = k.fixture("serving window"), k.fixture("dish dispenser")
    plating = k.fixture("counter")  # the dish is filled here
    meat, bun = k.new("meat"), k.new("bun")
    toppings = [bun] + ([k.new("lettuce")] if with_lettuce else [])
    dish, burger = k.new("dish"), k.new("burger")
    k.recipes[pan] = ((meat,), meat)  # the chopped patty fries; it stays meat, then ready
    _leftover(k, [meat, *toppings])
    put_dish = Op("put", dish, plating)
    take_dish = Op("take", dish, plating, needs=tuple(toppings))
    plate = Op("plate", dish, pan, makes=burger)
    # the empty dish goes down first; whoever fills it last need not be who takes it to the pan
    plan.route([Op("take", dish, dishes), put_dish, take_dish, plate, Op("serve", dish, window)], cut=[2])
    frying = Op("put", meat, pan)
    plan.route(_fetch(k, meat, True, boards[0]) + [frying])
    plan.require(plate, frying)
    for item in _shuffled(rng, toppings):
        fill = Op("fill", item, plating, into=dish)
        plan.route(_fetch(k, item, k.kinds[item] == "lettuce", boards[-1]) + [fill])
        plan.require(fill, put_dish)
        plan.require(take_dish, fill)
    for _ in range(int(rng.integers(0, 2))):
        k.fixture("counter")
    return k.run(plan.segments)


# -- venues, labels, the command -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Venue:
    name: str  # the spec's `venue:` value
    stem: str  # the spec file's stem in specs/
    labels: tuple[tuple[str, Callable[[np.random.Generator], Stage]], ...]


VENUES = (
    Venue("restaurant", "restaurant", (("take orders", take_orders), ("serve food", serve_food),
                                       ("serve wine", serve_wine))),
    Venue("reception", "reception", (("front desk reception", front_desk_reception),)),
    Venue("barber shop", "barber", (("barber service", barber_service),)),
    Venue("presentation room", "presentation", (("presentation", presentation),)),
    Venue("kitchen", "kitchen", (("prepare cake", prepare_cake), ("cook burger", cook_burger))),
)
ALL = "all"


def venues(name: str) -> list[Venue]:
    """The venues ``name`` selects: a spec's venue name, its file stem, or ``all``.

    >>> [v.name for v in venues("barber")], len(venues("all"))
    (['barber shop'], 5)
    """
    if name == ALL:
        return list(VENUES)
    for venue in VENUES:
        if name in (venue.name, venue.stem):
            return [venue]
    choices = ", ".join(sorted({v.name for v in VENUES} | {v.stem for v in VENUES} | {ALL}))
    raise UserError(f"no simulated venue {name!r}; choose one of {choices}")


def simulate_one(label: str, seed: int, index: int) -> Snippet:
    """Sequence ``index`` of ``label``: its generator depends on the seed, the label and the index only."""
    for venue in VENUES:
        for k, (name, script) in enumerate(venue.labels):
            if name == label:
                entropy = [seed % 2**64, VENUES.index(venue), k, index]
                stage = script(np.random.default_rng(np.random.SeedSequence(entropy)))
                return Snippet(label, venue.name, stage.keyframes(), source=SOURCE)
    raise ValueError(f"no simulated label {label!r}")


def simulate(venue: str, sequences: int = DEFAULT_SEQUENCES, seed: int = 0) -> list[Sequence]:
    """``sequences`` sequences of every label of ``venue`` (a name, a spec stem or ``all``), split by hash."""
    snippets = {}
    for v in venues(venue):
        for label, _ in v.labels:
            slug = label.replace(" ", "-")
            for i in range(sequences):
                snippets[f"synthetic/{v.stem}/{slug}/{i:05d}"] = simulate_one(label, seed, i)
    splits = split_by_hash(snippets, seed=seed)
    return [Sequence(key, splits[key], snippet) for key, snippet in snippets.items()]
