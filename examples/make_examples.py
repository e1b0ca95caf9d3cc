"""Write the reference problems: the paper's example activities as keyframe description files.

Each activity is written here as a cast (node id -> category) and one list of facts per keyframe, in
the words of the venue spec: ``("customer1", "sit on", "chair1")`` is an interaction edge,
``("customer1", "sitting")`` a status (a self edge). The files are written through
:mod:`snippet.io`, so they are in the project's canonical form (edges sorted by source and target,
categories sorted) and read back to the same bytes.

Run from the repository root::

    .venv/bin/python examples/make_examples.py           # rewrite examples/*.json
    .venv/bin/python examples/make_examples.py --check   # exit 1 if a file differs from what it writes

The activities follow the paper's figures: take orders (Fig. 1), serve wine (Fig. 3), serve food, front
desk reception, barber service and presentation (Fig. 8, section 6.1.1), and an Overcooked-style onion
soup (section 7.2). They are hand-written, not generated.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from snippet.io import dumps, snippet_to_dict
from snippet.model import Edge, KeyframeDescription, Node, Snippet

HERE = Path(__file__).resolve().parent

# A fact: (node, status) for a self edge or (source, interaction, target) for an interaction edge.
Fact = tuple[str, str] | tuple[str, str, str]


@dataclass(frozen=True)
class Activity:
    """One reference problem: where it is written, its label, venue and keyframes."""

    file: str
    label: str
    venue: str
    source: str
    keyframes: tuple[KeyframeDescription, ...]

    def snippet(self) -> Snippet:
        return Snippet(self.label, self.venue, self.keyframes, source=self.source)

    def text(self) -> str:
        return dumps(snippet_to_dict(self.snippet()))


def keyframe(cast: dict[str, str], facts: Iterable[Fact], absent: Iterable[str] = ()) -> KeyframeDescription:
    """A keyframe description with every cast member except ``absent``, and the edges of ``facts``."""
    absent = set(absent)
    unknown = absent - set(cast)
    if unknown:
        raise ValueError(f"absent ids not in the cast: {sorted(unknown)}")
    nodes = tuple(Node(node_id, category) for node_id, category in cast.items() if node_id not in absent)
    edges = []
    for fact in facts:
        if len(fact) == 2:
            node_id, status = fact
            edges.append(Edge(node_id, node_id, frozenset({status})))
        else:
            source, category, target = fact
            edges.append(Edge(source, target, frozenset({category})))
    return KeyframeDescription(nodes, tuple(edges))


# -- building blocks shared by the activities ---------------------------------------------------------


def seated(person: str, seat: str, at: str | None = None) -> list[Fact]:
    """A person sitting on a seat, at the side of a table or desk when ``at`` is given (Fig. 1)."""
    facts: list[Fact] = [(person, "sit on", seat), (person, "sitting")]
    if at is not None:
        facts.append((person, "on the side of", at))
    return facts


def talking(a: str, b: str) -> list[Fact]:
    """Two characters talking to each other (talk to is directed: one edge each way)."""
    return [(a, "talk to", b), (b, "talk to", a)]


def on(item: str, surface: str, owner: str | None = None) -> list[Fact]:
    """An item on a top surface, belonging to ``owner`` when given (section 6.1.1: reachable by them)."""
    facts: list[Fact] = [(item, "above", surface)]
    if owner is not None:
        facts.append((item, "belong", owner))
    return facts


# -- restaurant ---------------------------------------------------------------------------------------


def take_orders() -> Activity:
    """Fig. 1: a waiter takes the orders of two seated customers holding menus (4 keyframes)."""
    cast = {"table": "table", "chair1": "chair", "chair2": "chair", "customer1": "customer",
            "customer2": "customer", "menu1": "menu", "menu2": "menu", "waiter": "waiter"}
    both_seated = seated("customer1", "chair1", "table") + seated("customer2", "chair2", "table")
    frames = [
        # both customers read their menus; the waiter walks over
        [*both_seated, ("customer1", "hold", "menu1"), ("customer1", "look at", "menu1"),
         ("customer2", "hold", "menu2"), ("customer2", "look at", "menu2"), ("waiter", "walking")],
        # the waiter takes customer1's order
        [*both_seated, ("customer1", "hold", "menu1"), ("customer2", "hold", "menu2"),
         ("customer2", "look at", "menu2"), ("waiter", "on the side of", "table"),
         *talking("waiter", "customer1"), ("waiter", "standing")],
        # customer1 has put the menu down and watches; the waiter takes customer2's order
        [*both_seated, *on("menu1", "table"), ("customer2", "hold", "menu2"),
         ("waiter", "on the side of", "table"), *talking("waiter", "customer2"),
         ("customer1", "look at", "waiter"), ("waiter", "standing")],
        # both menus are down, the customers talk, the waiter leaves
        [*both_seated, *on("menu1", "table"), *on("menu2", "table"), *talking("customer1", "customer2"),
         ("waiter", "walking")],
    ]
    return Activity("take-orders.json", "take orders", "restaurant", "hand-written after the paper's Fig. 1",
                    tuple(keyframe(cast, f) for f in frames))


def serve_food() -> Activity:
    """Fig. 8: a waitress observes two seated customers and serves them one by one (8 keyframes)."""
    cast = {"table": "table", "chair1": "chair", "chair2": "chair", "customer1": "customer",
            "customer2": "customer", "waitress": "waitress", "plate1": "plate", "plate2": "plate"}
    both_seated = seated("customer1", "chair1", "table") + seated("customer2", "chair2", "table")
    at_table = [("waitress", "on the side of", "table"), ("waitress", "standing")]
    plate1_served = on("plate1", "table", "customer1")
    plate2_served = on("plate2", "table", "customer2")
    frames = [
        # the customers talk; the waitress brings the first plate and watches them
        ([*both_seated, *talking("customer1", "customer2"), ("waitress", "walking"),
          ("waitress", "hold", "plate1"), ("waitress", "look at", "customer1")], ["plate2"]),
        # at the table, she talks to customer1
        ([*both_seated, *at_table, ("waitress", "hold", "plate1"), *talking("waitress", "customer1"),
          ("customer2", "look at", "waitress")], ["plate2"]),
        # she puts the plate down in front of customer1
        ([*both_seated, *at_table, *plate1_served, ("waitress", "look at", "plate1"),
          ("customer1", "look at", "plate1"), ("customer2", "look at", "waitress")], ["plate2"]),
        # customer1 eats; the waitress fetches the second plate while customer2 waits
        ([*both_seated, *plate1_served, ("customer1", "eating"), ("customer1", "look at", "plate1"),
          ("waitress", "walking"), ("waitress", "hold", "plate2"), ("customer2", "look at", "waitress")], []),
        # back at the table, she talks to customer2
        ([*both_seated, *at_table, *plate1_served, ("customer1", "eating"), ("customer1", "look at", "plate1"),
          ("waitress", "hold", "plate2"), *talking("waitress", "customer2")], []),
        # she puts the plate down in front of customer2
        ([*both_seated, *at_table, *plate1_served, *plate2_served, ("customer1", "eating"),
          ("customer1", "look at", "plate1"), ("waitress", "look at", "plate2"),
          ("customer2", "look at", "plate2")], []),
        # she asks customer1 whether everything is fine; customer2 eats
        ([*both_seated, *at_table, *plate1_served, *plate2_served, *talking("waitress", "customer1"),
          ("customer2", "eating"), ("customer2", "look at", "plate2")], []),
        # she leaves; both eat and talk
        ([*both_seated, *plate1_served, *plate2_served, ("customer1", "eating"), ("customer2", "eating"),
          *talking("customer1", "customer2"), ("waitress", "walking")], []),
    ]
    return Activity("serve-food.json", "serve food", "restaurant", "hand-written after the paper's Fig. 8",
                    tuple(keyframe(cast, f, absent) for f, absent in frames))


def serve_wine() -> Activity:
    """Fig. 3: a waiter pours wine into the glasses of two seated customers (5 keyframes)."""
    cast = {"table": "table", "chair1": "chair", "chair2": "chair", "customer1": "customer",
            "customer2": "customer", "waiter": "waiter", "bottle": "bottle", "glass1": "wine glass",
            "glass2": "wine glass"}
    both_seated = seated("customer1", "chair1", "table") + seated("customer2", "chair2", "table")
    at_table = [("waiter", "on the side of", "table"), ("waiter", "hold", "bottle")]
    frames = [
        # the customers talk; the waiter comes with the bottle
        [*both_seated, *on("glass1", "table", "customer1"), *on("glass2", "table", "customer2"),
         *talking("customer1", "customer2"), ("waiter", "walking"), ("waiter", "hold", "bottle")],
        # he offers the wine
        [*both_seated, *on("glass1", "table", "customer1"), *on("glass2", "table", "customer2"), *at_table,
         ("waiter", "standing"), *talking("waiter", "customer1"), ("customer2", "look at", "waiter")],
        # he pours into customer1's glass
        [*both_seated, *on("glass1", "table", "customer1"), *on("glass2", "table", "customer2"), *at_table,
         ("waiter", "pouring"), ("waiter", "in contact with", "glass1"), ("waiter", "look at", "glass1"),
         ("customer1", "look at", "glass1")],
        # customer1 drinks; he pours into customer2's glass
        [*both_seated, ("customer1", "hold", "glass1"), ("customer1", "drinking"),
         *on("glass2", "table", "customer2"), *at_table, ("waiter", "pouring"),
         ("waiter", "in contact with", "glass2"), ("waiter", "look at", "glass2"),
         ("customer2", "look at", "glass2")],
        # he leaves; the customers drink and talk
        [*both_seated, ("customer1", "hold", "glass1"), ("customer2", "hold", "glass2"),
         ("customer1", "drinking"), ("customer2", "drinking"), *talking("customer1", "customer2"),
         ("waiter", "walking"), ("waiter", "hold", "bottle")],
    ]
    return Activity("serve-wine.json", "serve wine", "restaurant", "hand-written after the paper's Fig. 3",
                    tuple(keyframe(cast, f) for f in frames))


# -- front desk reception -------------------------------------------------------------------------------


def front_desk_reception() -> Activity:
    """Fig. 8: a waiter guides a customer to the receptionist and leaves; the customer's bag ends on the
    desk's upper surface, on the customer's (front) side (sections 6.1.1 and 6.2.1; 5 keyframes)."""
    cast = {"desk": "desk", "receptionist": "receptionist", "waiter": "waiter", "customer1": "customer",
            "bag1": "bag", "documents1": "documents"}
    behind_desk = [("receptionist", "on the side of", "desk"), ("receptionist", "standing")]
    at_desk = [("customer1", "on the side of", "desk"), ("customer1", "standing")]
    frames = [
        # the waiter walks the customer, who carries a bag, towards the desk
        ([*behind_desk, *on("documents1", "desk"), ("receptionist", "look at", "documents1"),
          ("waiter", "walking"), ("waiter", "next to", "customer1"), ("waiter", "talk to", "customer1"),
          ("customer1", "walking"), ("customer1", "hold", "bag1"), ("customer1", "look at", "waiter")], []),
        # at the desk, the waiter introduces the customer
        ([*behind_desk, ("receptionist", "greeting"), *on("documents1", "desk"), *at_desk,
          ("customer1", "hold", "bag1"), ("customer1", "look at", "receptionist"),
          ("waiter", "on the side of", "desk"), ("waiter", "standing"), *talking("waiter", "receptionist")], []),
        # the waiter leaves; the customer puts the bag on the desk and talks to the receptionist
        ([*behind_desk, *on("documents1", "desk"), *at_desk, *on("bag1", "desk", "customer1"),
          *talking("customer1", "receptionist"), ("waiter", "walking")], []),
        # the receptionist takes the documents and writes; the customer waits
        ([*behind_desk, ("receptionist", "writing"), ("receptionist", "hold", "documents1"),
          ("receptionist", "look at", "documents1"), *at_desk, ("customer1", "waiting"),
          ("customer1", "look at", "receptionist"), *on("bag1", "desk", "customer1")], ["waiter"]),
        # the documents are back on the desk; they talk; the bag stays on the desk by the customer
        ([*behind_desk, *on("documents1", "desk"), *at_desk, *on("bag1", "desk", "customer1"),
          *talking("customer1", "receptionist")], ["waiter"]),
    ]
    return Activity("front-desk-reception.json", "front desk reception", "reception",
                    "hand-written after the paper's Fig. 8", tuple(keyframe(cast, f, absent) for f, absent in frames))


# -- barber shop ----------------------------------------------------------------------------------------


def barber_service() -> Activity:
    """Fig. 8: a customer waits, takes the barber chair under a cape; the barber cuts, combs and applies gel,
    reaching the customer's head (section 6.1.1; 5 keyframes)."""
    cast = {"barber_chair": "barber chair", "mirror": "mirror", "waiting_chair": "waiting chair",
            "barber": "barber", "customer1": "customer", "scissors": "scissors", "comb": "comb", "gel": "gel",
            "cape": "cape"}
    # the barber chair stands in front of the mirror station, with room for the barber's hands in between
    in_the_chair = [*seated("customer1", "barber_chair"), ("customer1", "next to", "mirror"),
                    ("customer1", "look at", "mirror"), ("customer1", "wear", "cape")]
    at_work = [("barber", "in contact with", "customer1"), ("barber", "standing"),
               ("barber", "on the side of", "barber_chair")]
    frames = [
        # the customer waits; the barber invites them over
        [*seated("customer1", "waiting_chair"), ("customer1", "waiting"), *talking("barber", "customer1"),
         ("barber", "on the side of", "barber_chair"), ("barber", "standing"), *on("cape", "mirror"),
         *on("scissors", "mirror"), *on("comb", "mirror"), *on("gel", "mirror")],
        # the customer sits in the barber chair wearing the cape; the barber looks at the hair
        [*in_the_chair, *at_work, ("barber", "look at", "customer1"), *on("scissors", "mirror"),
         *on("comb", "mirror"), *on("gel", "mirror")],
        # cutting
        [*in_the_chair, *at_work, ("barber", "cutting"), ("barber", "hold", "scissors"),
         ("barber", "look at", "customer1"), *on("comb", "mirror"), *on("gel", "mirror")],
        # combing
        [*in_the_chair, *at_work, ("barber", "combing"), ("barber", "hold", "comb"),
         ("barber", "look at", "customer1"), *on("scissors", "mirror"), *on("gel", "mirror")],
        # applying gel; they talk through the mirror
        [*in_the_chair, *at_work, ("barber", "applying gel"), ("barber", "hold", "gel"),
         ("barber", "talk to", "customer1"), *on("scissors", "mirror"), *on("comb", "mirror")],
    ]
    return Activity("barber-service.json", "barber service", "barber shop", "hand-written after the paper's Fig. 8",
                    tuple(keyframe(cast, f) for f in frames))


# -- presentation room ----------------------------------------------------------------------------------


def presentation() -> Activity:
    """Fig. 8: a presenter talks from the lectern, points at the screen, answers a raised hand (4 keyframes)."""
    members = ["member1", "member2", "member3"]
    cast = {"screen": "screen", "lectern": "lectern", "laptop": "laptop", "pointer": "pointer",
            "presenter": "presenter"}
    cast.update({f"chair{i}": "audience chair" for i in range(1, 4)})
    cast.update({m: "audience member" for m in members})
    audience = [fact for i, m in enumerate(members, 1) for fact in seated(m, f"chair{i}")]

    def watching(*who: str) -> list[Fact]:
        return [(m, "look at", "screen") for m in who]

    frames = [
        # at the lectern, the presenter starts from the laptop; the audience watches the screen
        [*audience, *watching(*members), ("presenter", "on the side of", "lectern"), ("presenter", "standing"),
         ("presenter", "presenting"), ("presenter", "look at", "laptop"), *on("laptop", "lectern"),
         *on("pointer", "lectern")],
        # with the pointer, at the screen
        [*audience, *watching(*members), ("presenter", "next to", "screen"), ("presenter", "pointing"),
         ("presenter", "hold", "pointer"), ("presenter", "look at", "screen"), *on("laptop", "lectern")],
        # member2 raises a hand and asks; the others turn to member2
        [*audience, ("member2", "raising hand"), *talking("presenter", "member2"),
         ("member1", "look at", "member2"), *watching("member3"), ("presenter", "next to", "screen"),
         ("presenter", "standing"), ("presenter", "hold", "pointer"), *on("laptop", "lectern")],
        # back at the lectern, the pointer put down; the audience applauds
        [*audience, *((m, "clapping") for m in members), *((m, "look at", "presenter") for m in members),
         ("presenter", "on the side of", "lectern"), ("presenter", "standing"), ("presenter", "look at", "member1"),
         *on("laptop", "lectern"), *on("pointer", "lectern")],
    ]
    return Activity("presentation.json", "presentation", "presentation room", "hand-written after the paper's Fig. 8",
                    tuple(keyframe(cast, f) for f in frames))


# -- Overcooked-style kitchen ---------------------------------------------------------------------------


def cook_onion_soup() -> Activity:
    """Section 7.2: two chefs put three onions into a pot, the soup cooks, one chef serves it (6 keyframes)."""
    cast = {"counter1": "counter", "counter2": "counter", "pot1": "pot", "onion_dispenser": "onion dispenser",
            "tomato_dispenser": "tomato dispenser", "dish_dispenser": "dish dispenser",
            "serving_window": "serving window", "chef1": "chef", "chef2": "chef", "onion1": "onion",
            "onion2": "onion", "onion3": "onion", "dish1": "dish", "soup1": "soup"}
    frames = [
        # chef1 takes an onion at the dispenser; chef2 brings another one
        ([("chef1", "on the side of", "onion_dispenser"), ("chef1", "standing"), ("chef1", "hold", "onion1"),
          ("chef1", "look at", "onion_dispenser"), ("chef2", "walking"), ("chef2", "hold", "onion2")],
         ["onion3", "dish1", "soup1"]),
        # chef1 puts the onion into the pot; chef2 waits beside it
        ([("chef1", "on the side of", "pot1"), ("chef1", "standing"), ("chef1", "look at", "pot1"),
          ("onion1", "inside", "pot1"), ("chef2", "on the side of", "pot1"), ("chef2", "standing"),
          ("chef2", "hold", "onion2"), ("chef2", "look at", "pot1")], ["onion3", "dish1", "soup1"]),
        # chef2 adds the second onion; chef1 fetches the third
        ([("onion1", "inside", "pot1"), ("onion2", "inside", "pot1"), ("chef2", "on the side of", "pot1"),
          ("chef2", "standing"), ("chef2", "look at", "pot1"), ("chef1", "on the side of", "onion_dispenser"),
          ("chef1", "standing"), ("chef1", "hold", "onion3")], ["dish1", "soup1"]),
        # the third onion is in and the pot cooks; chef2 takes a dish and tells chef1
        ([("onion1", "inside", "pot1"), ("onion2", "inside", "pot1"), ("onion3", "inside", "pot1"),
          ("pot1", "cooking"), ("chef1", "on the side of", "pot1"), ("chef1", "standing"),
          ("chef1", "look at", "pot1"), ("chef2", "on the side of", "dish_dispenser"), ("chef2", "standing"),
          ("chef2", "hold", "dish1"), *talking("chef1", "chef2")], ["soup1"]),
        # the soup is ready; chef2 comes with the dish, chef1 steps to the counter
        ([("soup1", "inside", "pot1"), ("soup1", "ready"), ("chef2", "on the side of", "pot1"),
          ("chef2", "standing"), ("chef2", "hold", "dish1"), ("chef2", "look at", "soup1"),
          ("chef1", "next to", "counter1"), ("chef1", "standing"), ("chef1", "look at", "chef2")],
         ["onion1", "onion2", "onion3"]),
        # chef2 serves the soup in its dish at the serving window
        ([("soup1", "inside", "dish1"), *on("dish1", "serving_window"), ("chef2", "on the side of", "serving_window"),
          ("chef2", "standing"), ("chef2", "look at", "dish1"), ("chef1", "walking")],
         ["onion1", "onion2", "onion3"]),
    ]
    return Activity("cook-onion-soup.json", "cook onion soup", "kitchen", "hand-written after the paper's section 7.2",
                    tuple(keyframe(cast, f, absent) for f, absent in frames))


ACTIVITIES = (take_orders, serve_food, serve_wine, front_desk_reception, barber_service, presentation,
              cook_onion_soup)


def build_all() -> list[Activity]:
    """Every reference problem, in a fixed order."""
    return [make() for make in ACTIVITIES]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with the files instead of writing them")
    parser.add_argument("--out", type=Path, default=HERE, help="folder to write into (default: examples/)")
    args = parser.parse_args(argv)
    from snippet.io import atomic_write_text

    stale = []
    for activity in build_all():
        path = args.out / activity.file
        text = activity.text()
        if args.check:
            if not path.exists() or path.read_text(encoding="utf-8") != text:
                stale.append(str(path))
        else:
            atomic_write_text(path, text)
            print(f"wrote {path} ({len(activity.keyframes)} keyframes)")
    if stale:
        print("out of date (run examples/make_examples.py): " + ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
