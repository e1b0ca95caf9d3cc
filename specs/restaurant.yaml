# A restaurant: tables and chairs, customers and serving staff, plates, menus, wine.
# Units are metres and radians. Local frames: +x is an instance's forward direction, +y its left.
format: activity-snippets/spec
version: 1
venue: restaurant
description: Dining room with tables, chairs, customers, waiters and waitresses.

room:
  size: [8.0, 6.0]          # x and y extent, centred on the origin
  center: table             # the furniture category fixed at the room's centre
  doors:                    # guests come in and leave through the front door, in the middle of the south wall
    - {at: [0.0, -3], width: 1.0}

# Geometry shared by every character category (each may override any part).
characters:
  footprint: {circle: 0.25}             # the bounding circle of the coarse 2D stage
  bands:                                # colliders of the fine 3D stage
    - {name: legs, from: 0.0, to: 0.6, footprint: {circle: 0.14}, offset: [0.15, 0.0]}   # knees reach forward
    - {name: torso, from: 0.6, to: 1.45, footprint: {circle: 0.2}}
  head: {height: 1.6, offset: [0.05, 0.0]}
  hands:                                # held items go to the first free hand: right, then left
    - {height: 1.0, offset: [0.3, -0.15]}
    - {height: 1.0, offset: [0.3, 0.15]}

nodes:
  customer: {kind: character, roles: [guest]}
  # the staff stand and walk all the time: their legs are under their hips, not forward like a sitter's knees
  # (a waiter walking up to a seated guest does not sweep a chair's seat with the knees)
  waiter:
    kind: character
    roles: [staff]
    bands:
      - {name: legs, from: 0.0, to: 0.6, footprint: {circle: 0.14}, offset: [0.05, 0.0]}
      - {name: torso, from: 0.6, to: 1.45, footprint: {circle: 0.2}}
  waitress:
    kind: character
    roles: [staff]
    bands:
      - {name: legs, from: 0.0, to: 0.6, footprint: {circle: 0.14}, offset: [0.05, 0.0]}
      - {name: torso, from: 0.6, to: 1.45, footprint: {circle: 0.2}}

  table:
    kind: furniture
    roles: [surface]
    footprint: {box: [0.8, 1.2]}
    bands:
      - {name: top, from: 0.7, to: 0.75}            # free space under the top: legs fit
      - {name: legs, from: 0.0, to: 0.7, footprint: {circle: 0.06}}
    tops:
      top: {height: 0.75}
  chair:
    kind: furniture
    roles: [seating]
    footprint: {box: [0.45, 0.45]}
    bands:
      - {name: seat, from: 0.0, to: 0.47}
      - {name: back, from: 0.47, to: 0.95, footprint: {box: [0.06, 0.45]}, offset: [-0.2, 0.0]}
    seat: {height: 0.47}

  # a plate's top is its well, inside the rim: one serving of food lies there, and goes where the plate goes
  plate:
    kind: item
    footprint: {circle: 0.13}
    bands: [{from: 0.0, to: 0.03}]
    tops:
      top: {height: 0.02, footprint: {circle: 0.11}, capacity: 1}
  food: {kind: item, footprint: {circle: 0.1}, bands: [{from: 0.0, to: 0.08}]}
  menu: {kind: item, roles: [facing], stacks: true, footprint: {box: [0.3, 0.22]}, bands: [{from: 0.0, to: 0.01}]}
  wine glass: {kind: item, footprint: {circle: 0.04}, bands: [{from: 0.0, to: 0.2}]}
  bottle: {kind: item, footprint: {circle: 0.05}, bands: [{from: 0.0, to: 0.32}]}

edges:
  on the side of:
    reverse: has at its side
    templates:
      # Section 6.1.1: the nearest point on the furniture's boundary (rules.sides may narrow it)
      - kind: position
        D: 0.4
        d: dist(u.position, nearest(v.boundary, u.position))
        when: v is furniture
      - kind: position
        D: 0.4
        d: dist(u.position, v.position)
        when: v is not furniture
      # Section 6.1.2: face the furniture, against the boundary's normal at the nearest point (at a corner:
      # towards the corner). A chair at a table faces it too (the implicit rule "the seat faces the table")
      - kind: orientation
        s: dot(u.forward, -normal(v.boundary, u.position))
        when: (u is character or u is seating) and v is furniture

  in contact with:
    reverse: contacted by
    templates:
      # within reach: v's footprint no further than 0.3 m from u (section 6.1.1's D for contact)
      - kind: position
        D: 0.3
        d: dist(u.position, v.boundary)

  belong:
    reverse: owns
    templates:
      # the object is within its owner's reach (measured to its footprint, as for contact)
      - kind: position
        D: 0.3
        d: dist(v.position, u.boundary)

  next to:
    reverse: has next to it
    templates:
      - kind: position
        D: 0.8
        d: dist(u.position, nearest(v.boundary, u.position))
        when: v is furniture
      - kind: position
        D: 0.8
        d: dist(u.position, v.position)
        when: v is not furniture

  look at:
    reverse: looked at by
    templates:
      - kind: orientation
        s: dot(u.head_forward, dir(u.head, v.position))
        when: u is character
      # auxiliary (6.1.2): an object with a front that is looked at faces back
      - kind: orientation
        auxiliary: true
        s: dot(v.forward, dir(v.position, u.position))
        when: v is facing

  talk to:
    reverse: talked to by
    templates:
      - name: head towards
        kind: orientation
        s: dot(u.head_forward, dir(u.head, v.head))
        when: u is character and v is character
      - name: body towards      # the body turns to whom it talks to, within 60 degrees: the head does the rest
        kind: orientation
        s: dot(u.forward, dir(u.position, v.position))
        when: u is staff and v is character   # staff stand; a seated guest's body keeps to its seat
        tolerance: 60
      - kind: position
        D: 1.5
        d: dist(u.position, v.position)

  sit on:
    reverse: sat on by
    when: u is character and v is seating
    templates:
      - kind: attachment      # section 6.1.3: the sitter is merged with the chair
        parent: v
        anchor: seat
      - kind: orientation     # auxiliary: a sitter faces the way the chair faces
        auxiliary: true
        s: dot(u.forward, v.forward)

  hold:
    reverse: held by
    when: u is character and v is item
    templates:
      - kind: attachment      # the held item follows the holder's hand
        parent: u
        anchor: hand

  above:
    reverse: below
    when: u is item and v is surface or u is food and v is plate    # on a table, or food on a plate
    templates:
      - kind: attachment      # the child slides freely on the parent's top surface
        parent: v
        anchor: top
        free: true
      - kind: position        # and its whole footprint stays on the top: none of it in the air
        D: 0.0
        d: overhang(u.footprint, v.top)

  # statuses: self edges, used for animation labels only
  walking: {self: true}
  standing: {self: true}
  sitting: {self: true}
  eating: {self: true}
  drinking: {self: true}
  ordering: {self: true}
  pouring: {self: true}

rules:
  # which point of v a contact reaches
  regions: []
  # where an unattached movable item may be bound
  surfaces:
    - when: u is food                 # food nobody holds lies on a plate (one serving each), or on the table
      on: [plate, table]
    - when: u is item
      on: [table]

# What a keyframe description must obey besides the defaults (a sitter has a seat, one seat at a time, held
# or on one thing: docs/spec-language.md, "Description rules"). Two items in hand at most, as by default,
# but menus stack: a waiter collects a whole table's menus in one hand.
descriptions:
  - name: at most two items in hand
    links: [hand]
    role: parent
    at most: 2
    except: [menu]

implicit:
  # Section 6.1.1: after a character puts an item down, or before it picks one up, it is near the item
  - name: just put down
    when: u is character and had(hold) and not has(hold)
    add: in contact with
  - name: about to pick up
    when: u is character and will(hold) and not has(hold)
    add: in contact with
  # a chair whose sitter is at the side of a table stands at that side and faces the table itself, not only
  # through its sitter's "sit on" (which allows 15 degrees each way)
  - name: the seat faces the table
    via: sit on
    when: u is seating and v is furniture and has("on the side of")
    add: on the side of
