# An Overcooked-style kitchen (section 7.2): counters, pots on stoves, onion, tomato and dish dispensers,
# a serving window; chefs carry onions and tomatoes to the pots and serve soups in dishes.
# Two synthetic recipes add their own fixtures and items (generator/data/synthetic.py): a cake (chocolate,
# chopped honeycomb, flour and eggs mixed into batter, baked in the oven) and a burger (a bun, chopped
# lettuce and a chopped, fried patty of meat assembled on a dish).
# Units are metres and radians. Local frames: +x is an instance's forward direction, +y its left.
# Every piece of furniture is one 0.6 m grid tile, as in the game.
format: activity-snippets/spec
version: 1
venue: kitchen
description: Overcooked-style kitchen with counters, pots, dispensers, a serving window and chefs.

room:
  size: [6.0, 4.2]          # x and y extent, centred on the origin: 10 x 7 tiles
  doors:                    # where chefs come in and leave: the middle of the south wall
    - {at: [0.0, -2.1], width: 0.9}

# Geometry shared by every character category (each may override any part).
characters:
  footprint: {circle: 0.25}             # the bounding circle of the coarse 2D stage
  bands:                                # colliders of the fine 3D stage
    - {name: legs, from: 0.0, to: 0.6, footprint: {circle: 0.14}, offset: [0.05, 0.0]}
    - {name: torso, from: 0.6, to: 1.45, footprint: {circle: 0.2}}
  head: {height: 1.6, offset: [0.05, 0.0]}
  hands:                                # held items go to the first free hand: right, then left
    - {height: 1.0, offset: [0.3, -0.15]}
    - {height: 1.0, offset: [0.3, 0.15]}

nodes:
  chef: {kind: character, roles: [staff]}

  counter:
    kind: furniture
    roles: [surface]
    footprint: {box: [0.6, 0.6]}
    bands:
      - {name: body, from: 0.0, to: 0.9}
    tops:
      top: {height: 0.9}
  pot:
    # a pot on its stove; its top surface is the inside of the pot, where ingredients and soup go
    kind: furniture
    roles: [surface, container, cooker]
    produces: [soup]          # three ingredients in it cook into a soup (the evaluation's causality sources)
    footprint: {box: [0.6, 0.6]}
    bands:
      - {name: stove, from: 0.0, to: 0.9}
      - {name: pot, from: 0.9, to: 1.15, footprint: {circle: 0.18}}
    tops:
      inside: {height: 0.95, footprint: {circle: 0.16}}
  onion dispenser:
    kind: furniture
    roles: [dispenser]
    produces: [onion]
    footprint: {box: [0.6, 0.6]}
    bands: [{name: crate, from: 0.0, to: 0.9}]
  tomato dispenser:
    kind: furniture
    roles: [dispenser]
    produces: [tomato]
    footprint: {box: [0.6, 0.6]}
    bands: [{name: crate, from: 0.0, to: 0.9}]
  dish dispenser:
    kind: furniture
    roles: [dispenser]
    produces: [dish]
    footprint: {box: [0.6, 0.6]}
    bands: [{name: rack, from: 0.0, to: 0.9}]
  serving window:
    kind: furniture
    roles: [surface, serving]   # serving: what is put here is served (the interactive player's "serve")
    footprint: {box: [0.6, 1.2]}
    bands:
      - {name: sill, from: 0.0, to: 1.0}
    tops:
      top: {height: 1.0}

  # -- the synthetic recipes' fixtures (prepare cake, cook burger), one tile each --
  chocolate dispenser:
    kind: furniture
    roles: [dispenser]
    produces: [chocolate]
    footprint: {box: [0.6, 0.6]}
    bands: [{name: crate, from: 0.0, to: 0.9}]
  honeycomb dispenser:
    kind: furniture
    roles: [dispenser]
    produces: [honeycomb]
    footprint: {box: [0.6, 0.6]}
    bands: [{name: crate, from: 0.0, to: 0.9}]
  flour dispenser:
    kind: furniture
    roles: [dispenser]
    produces: [flour]
    footprint: {box: [0.6, 0.6]}
    bands: [{name: crate, from: 0.0, to: 0.9}]
  egg dispenser:
    kind: furniture
    roles: [dispenser]
    produces: [egg]
    footprint: {box: [0.6, 0.6]}
    bands: [{name: crate, from: 0.0, to: 0.9}]
  bun dispenser:
    kind: furniture
    roles: [dispenser]
    produces: [bun]
    footprint: {box: [0.6, 0.6]}
    bands: [{name: crate, from: 0.0, to: 0.9}]
  meat dispenser:
    kind: furniture
    roles: [dispenser]
    produces: [meat]
    footprint: {box: [0.6, 0.6]}
    bands: [{name: crate, from: 0.0, to: 0.9}]
  lettuce dispenser:
    kind: furniture
    roles: [dispenser]
    produces: [lettuce]
    footprint: {box: [0.6, 0.6]}
    bands: [{name: crate, from: 0.0, to: 0.9}]
  chopping board:
    # a counter with a board on it: an item lies on the board while a chef chops it (chopping keeps the
    # item, so the board produces nothing)
    kind: furniture
    roles: [surface]
    footprint: {box: [0.6, 0.6]}
    bands:
      - {name: body, from: 0.0, to: 0.9}
      - {name: board, from: 0.9, to: 0.93, footprint: {box: [0.45, 0.3]}}
    tops:
      top: {height: 0.93, footprint: {box: [0.4, 0.26]}}
  mixer:
    # a stand mixer's bowl on a counter: chocolate, honeycomb, flour and egg in it mix (`cooking`) into batter
    kind: furniture
    roles: [surface, container, cooker]
    produces: [batter]
    footprint: {box: [0.6, 0.6]}
    bands:
      - {name: stand, from: 0.0, to: 0.9}
      - {name: bowl, from: 0.9, to: 1.15, footprint: {circle: 0.17}}
    tops:
      # what goes into the bowl mixes: chocolate, honeycomb, flour and an egg overlap there, as they do
      inside: {height: 0.95, footprint: {circle: 0.14}, shares: true}
  oven:
    # batter in the oven's chamber bakes (`cooking`) into a cake
    kind: furniture
    roles: [surface, container, cooker]
    produces: [cake]
    footprint: {box: [0.6, 0.6]}
    bands:
      - {name: cabinet, from: 0.0, to: 0.9}
    tops:
      inside: {height: 0.45, footprint: {circle: 0.2}}
  frying pan:
    # a pan on its stove: a chopped patty of meat fries (`cooking`) until `ready`; it stays meat, and the
    # burger is assembled on the dish that takes it (the carried dish is the burger's cause)
    kind: furniture
    roles: [surface, container, cooker]
    footprint: {box: [0.6, 0.6]}
    bands:
      - {name: stove, from: 0.0, to: 0.9}
      - {name: pan, from: 0.9, to: 0.97, footprint: {circle: 0.2}}
    tops:
      inside: {height: 0.92, footprint: {circle: 0.17}}

  onion: {kind: item, roles: [ingredient], footprint: {circle: 0.05}, bands: [{from: 0.0, to: 0.09}]}
  tomato: {kind: item, roles: [ingredient], footprint: {circle: 0.05}, bands: [{from: 0.0, to: 0.08}]}
  dish: {kind: item, roles: [container], footprint: {circle: 0.13}, bands: [{from: 0.0, to: 0.03}]}
  soup: {kind: item, roles: [food], footprint: {circle: 0.11}, bands: [{from: 0.0, to: 0.06}]}
  # the synthetic recipes' items
  chocolate: {kind: item, roles: [ingredient], footprint: {circle: 0.06}, bands: [{from: 0.0, to: 0.03}]}
  honeycomb: {kind: item, roles: [ingredient], footprint: {circle: 0.06}, bands: [{from: 0.0, to: 0.05}]}
  flour: {kind: item, roles: [ingredient], footprint: {circle: 0.08}, bands: [{from: 0.0, to: 0.15}]}
  egg: {kind: item, roles: [ingredient], footprint: {circle: 0.03}, bands: [{from: 0.0, to: 0.05}]}
  batter: {kind: item, roles: [ingredient], footprint: {circle: 0.1}, bands: [{from: 0.0, to: 0.06}]}
  cake: {kind: item, roles: [food], footprint: {circle: 0.11}, bands: [{from: 0.0, to: 0.1}]}
  bun: {kind: item, roles: [ingredient], footprint: {circle: 0.06}, bands: [{from: 0.0, to: 0.06}]}
  meat: {kind: item, roles: [ingredient], footprint: {circle: 0.05}, bands: [{from: 0.0, to: 0.02}]}
  lettuce: {kind: item, roles: [ingredient], footprint: {circle: 0.06}, bands: [{from: 0.0, to: 0.05}]}
  burger: {kind: item, roles: [food], footprint: {circle: 0.06}, bands: [{from: 0.0, to: 0.09}]}

edges:
  on the side of:
    reverse: has at its side
    templates:
      # Section 6.1.1: the nearest point on the furniture's boundary
      - name: near the furniture
        kind: position
        D: 0.4
        d: dist(u.position, nearest(v.boundary, u.position))
        when: v is furniture and u is not character
      # a chef stands at the fixture's front (the side rule below), facing it, not beyond either end of it:
      # beyond an end the offset from the nearest point of the front has a part along the front (square to
      # v.forward), which counts three times more, so the chef stays within 0.1 m of the front's span
      - name: in front of the fixture
        kind: position
        D: 0.4
        d: >-
          dist(u.position, nearest(v.boundary, u.position))
          + 3 * across(u.position - nearest(v.boundary, u.position), v.forward)
        when: v is furniture and u is character
      - name: near
        kind: position
        D: 0.4
        d: dist(u.position, v.position)
        when: v is not furniture
      # Section 6.1.2: face the furniture, against the boundary's normal at the nearest point
      - name: face the furniture
        kind: orientation
        s: dot(u.forward, -normal(v.boundary, u.position))
        when: u is character and v is furniture

  in contact with:
    reverse: contacted by
    templates:
      # within reach: v's footprint no further than 0.3 m (section 6.1.1's D for contact). Measured from u's
      # position elsewhere; a chef reaches with the hand, because what sits in a pot is 0.3 m into a 0.6 m
      # tile that the chef's body (0.2 m) cannot enter
      - name: reach with the hand
        kind: position
        D: 0.3
        d: dist(u.hand, v.boundary)
        when: u is character and v is not character
      - name: reach
        kind: position
        D: 0.3
        d: dist(u.position, v.boundary)
        when: u is not character and v is not character
      # two torsos (0.2 m each) keep their centres 0.4 m apart; an arm reaches 0.2 m further
      - name: reach a person
        kind: position
        D: 0.6
        d: dist(u.position, v.position)
        when: v is character

  belong:
    reverse: owns
    templates:
      # the object is within its owner's reach (measured to its footprint, as for contact)
      - name: reachable by the owner
        kind: position
        D: 0.3
        d: dist(v.position, u.boundary)

  next to:
    reverse: has next to it
    templates:
      - name: near the furniture
        kind: position
        D: 0.8
        d: dist(u.position, nearest(v.boundary, u.position))
        when: v is furniture
      - name: near
        kind: position
        D: 0.8
        d: dist(u.position, v.position)
        when: v is not furniture

  look at:
    reverse: looked at by
    templates:
      - name: head towards
        kind: orientation
        s: dot(u.head_forward, dir(u.head, v.position))
        when: u is character
      # no auxiliary "faces back" here: nothing in this kitchen has a front to turn (section 6.1.2)

  talk to:
    reverse: talked to by
    templates:
      # one head points one way: a chef who watches something in the same keyframe (the pot, while telling the
      # other chef the soup is on) keeps the eyes on it and talks over the shoulder; "look at" says where
      - name: head towards
        kind: orientation
        s: dot(u.head_forward, dir(u.head, v.head))
        when: u is character and v is character and not has("look at", any)
      - name: within earshot
        kind: position
        D: 1.5
        d: dist(u.position, v.position)

  hold:
    reverse: held by
    when: u is character and v is item
    templates:
      - kind: attachment      # the held item follows the holder's hand
        parent: u
        anchor: hand

  above:
    reverse: below
    when: u is item and v is surface
    templates:
      - kind: attachment      # the child slides freely on the parent's top surface
        parent: v
        anchor: top
        free: true
      - name: on the top      # its whole footprint on the top: none of it in the air
        kind: position
        D: 0.0
        d: overhang(u.footprint, v.top)

  inside:
    reverse: contains
    when: u is item and v is container
    templates:
      - name: in the pot      # ingredients and soup sit in the pot on the stove, side by side
        kind: attachment
        parent: v
        anchor: top
        free: true
        when: v is furniture
      - name: within the pot  # wholly inside it
        kind: position
        D: 0.0
        d: overhang(u.footprint, v.top)
        when: v is furniture
      - name: in the dish     # a soup served in a dish moves with the dish, on top of it
        kind: attachment
        parent: v
        anchor: position
        when: v is item
      - name: within the dish
        kind: position
        D: 0.0
        d: overhang(u.footprint, v.footprint)
        when: v is item

  # statuses: self edges, used for animation labels only
  walking: {self: true}
  standing: {self: true}
  cooking: {self: true}      # a pot (or the chef minding it) while the soup cooks
  ready: {self: true}        # a soup that is done
  chopping: {self: true}

rules:
  # a chef works at a fixture's front, the side it turns to the room, never at its end against the next one
  # or in a corner beside it, where there is no way out
  sides:
    - edges: [on the side of, next to]
      when: u is character and v is furniture
      side: front
  # which point of v a contact reaches
  regions: []
  # where an unattached movable item may be bound
  surfaces:
    - when: u is item
      on: [counter, serving window]

# What a keyframe description must obey besides the defaults (two items in hand, held or in one thing:
# docs/spec-language.md, "Description rules"): one dish of food in a pot or a dish at a time; the
# ingredients that cook into it are not counted.
descriptions:
  - name: one food in a container
    links: [inside]
    role: parent
    except: [ingredient]
    at most: 1
  # a soup fills its pot (its 0.11 m disc in the pot's 0.16 m): once it is there, the onions have become it,
  # and nothing else goes in until it is served
  - name: a food fills its container
    links: [inside]
    role: parent
    with: [food]
    at most: 1

# Where the fixtures stand, whatever the keyframes say: as in the game, along the walls, each with its back to
# one and its front to the room, which leaves the middle of the kitchen free for the chefs to walk; counters
# may also stand in the middle as islands, square to the walls.
placement:
  - name: square to the walls
    when: u is counter
    templates:
      - name: square
        kind: orientation
        # cos(4a) of the angle a between the counter's forward and the nearest wall's normal: 1 at every
        # quarter turn, -1 half-way between
        s: 2 * (2 * dot(u.forward, normal(walls, u.position)) ^ 2 - 1) ^ 2 - 1
        tolerance: 12         # degrees of 4a: 3 degrees of turn (a counter 10 degrees off the walls looks askew)
      - name: within the room
        kind: position
        D: 0.0
        d: overhang(u.footprint, room)
        weight: 20            # a centimetre through a wall weighs as much as a 2 cm collision
  - name: along the walls
    when: u is furniture and u is not counter
    templates:
      # a fixture is one constraint each (furniture keeps its pose through the snippet), against the chefs'
      # edges to it in every keyframe: it weighs as much as several of them
      - name: back to a wall
        kind: position
        D: 0.0
        d: dist(u.side(back), walls)
        weight: 5
      - name: facing the room
        kind: orientation
        s: dot(u.forward, -normal(walls, u.position))
        weight: 5
        tolerance: 3          # degrees: square to its wall, as a fitted kitchen is
      - name: within the room
        kind: position
        D: 0.0
        d: overhang(u.footprint, room)
        weight: 20            # a centimetre through a wall weighs as much as a 2 cm collision
  # a counter against a wall stands flush with it; an island leaves a passage to it a chef walks through: the
  # solver's passages between two fixtures (docs/spec-language.md, "Passages"), here against the walls. 0.5 m is
  # the kitchen's walking passage (a 0.4 m chef, the 0.05 m clearance and 0.05 m)
  - name: a passage to the walls
    when: u is counter
    templates:
      - name: flush or a walker off the walls
        kind: position
        D: 0.0
        d: max(0, min(dist(u.footprint, walls), 0.5 - dist(u.footprint, walls)))
        weight: 10

implicit:
  # Section 6.1.1: after a character puts an item down, or before it picks one up, it is near the item;
  # not when that keyframe has it walking or at a fixture already: it put the item down on its way (an
  # onion into the pot, then off to the dispenser for the next), or picks it up on its way, the animation
  # hands the item over where the walk passes it, and the keyframe's own edges say where it is
  - name: just put down
    when: u is character and had(hold) and not has(hold) and not has(walking) and not has("on the side of", any)
    add: in contact with
  - name: about to pick up
    when: u is character and will(hold) and not has(hold) and not has(walking) and not has("on the side of", any)
    add: in contact with
