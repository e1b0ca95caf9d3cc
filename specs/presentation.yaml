# A presentation room (the paper's Fig. 8, "presentation"): a screen the audience looks at, a lectern with
# a laptop, audience chairs, a presenter with a pointer.
# Units are metres and radians. Local frames: +x is an instance's forward direction, +y its left.
format: activity-snippets/spec
version: 1
venue: presentation room
description: Presentation room with a screen, a lectern, audience chairs, a presenter and an audience.

room:
  size: [9.0, 7.0]          # x and y extent, centred on the origin
  center: screen            # the furniture category fixed at the room's centre
  doors:                    # the audience comes in through the door at the back, in the middle of the south wall
    - {at: [0.0, -3.5], width: 1.0}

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
  presenter: {kind: character, roles: [speaker]}
  audience member: {kind: character, roles: [guest]}

  screen:
    # a projection screen on a stand; it is looked at, so it turns its front (+x) to the audience
    kind: furniture
    roles: [facing]
    footprint: {box: [0.1, 2.4]}
    bands:
      - {name: stand, from: 0.0, to: 0.9, footprint: {box: [0.1, 0.4]}}
      - {name: panel, from: 0.9, to: 2.4}
  lectern:
    kind: furniture
    roles: [surface]
    footprint: {box: [0.5, 0.6]}
    bands:
      - {name: body, from: 0.0, to: 1.1}
    tops:
      top: {height: 1.1}
  audience chair:
    kind: furniture
    roles: [seating]
    footprint: {box: [0.5, 0.5]}
    bands:
      - {name: seat, from: 0.0, to: 0.45}
      - {name: back, from: 0.45, to: 0.9, footprint: {box: [0.06, 0.5]}, offset: [-0.22, 0.0]}
    seat: {height: 0.45}

  laptop: {kind: item, roles: [facing], footprint: {box: [0.24, 0.33]}, bands: [{from: 0.0, to: 0.24}]}
  pointer: {kind: item, footprint: {box: [0.15, 0.03]}, bands: [{from: 0.0, to: 0.02}]}

edges:
  on the side of:
    reverse: has at its side
    templates:
      # Section 6.1.1: the nearest point on the furniture's boundary
      - name: near the furniture
        kind: position
        D: 0.4
        d: dist(u.position, nearest(v.boundary, u.position))
        when: v is furniture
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
      # within reach: v's footprint no further than 0.3 m from u (section 6.1.1's D for contact)
      - name: reach
        kind: position
        D: 0.3
        d: dist(u.position, v.boundary)
        when: v is not character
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
      # auxiliary (6.1.2): an object with a front that is looked at faces back (a laptop)
      - name: faces back
        kind: orientation
        auxiliary: true
        s: dot(v.forward, dir(v.position, u.position))
        when: v is facing and v is not screen
      # A screen serves a whole audience: it faces each viewer within a 30 degree viewing cone
      # (s reaches 1 once the angle is below 30 degrees, cos 30 = 0.866). The presenter's glance at it
      # does not turn it.
      - name: screen faces its audience
        kind: orientation
        auxiliary: true
        s: min(dot(v.forward, dir(v.position, u.position)) / 0.866, 1)
        when: v is screen and u is not presenter
      # a seat turns to what it is placed for (the implicit rule "an occupied chair faces the screen")
      - name: the seat turns to it
        kind: orientation
        s: dot(u.forward, dir(u.position, v.position))
        when: u is seating

  talk to:
    reverse: talked to by
    templates:
      - name: head towards
        kind: orientation
        s: dot(u.head_forward, dir(u.head, v.head))
        when: u is character and v is character
      - name: within earshot    # a presenter addresses the room
        kind: position
        D: 4.0
        d: dist(u.position, v.position)

  sit on:
    reverse: sat on by
    when: u is character and v is seating
    templates:
      - kind: attachment      # section 6.1.3: the sitter is merged with the chair
        parent: v
        anchor: seat
      - name: face as the seat faces    # auxiliary: a sitter faces the way the chair faces
        kind: orientation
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

  # statuses: self edges, used for animation labels only
  walking: {self: true}
  standing: {self: true}
  sitting: {self: true}
  presenting: {self: true}
  pointing: {self: true}
  raising hand: {self: true}
  clapping: {self: true}

rules:
  # which point of v a contact reaches
  regions: []
  # where an unattached movable item may be bound
  surfaces:
    - when: u is item
      on: [lectern]

implicit:
  # Section 6.1.1: after a character puts an item down, or before it picks one up, it is near the item
  - name: just put down
    when: u is character and had(hold) and not has(hold)
    add: in contact with
  - name: about to pick up
    when: u is character and will(hold) and not has(hold)
    add: in contact with
  # an audience chair with someone on it faces the screen, itself, not only through its sitter
  - name: an occupied chair faces the screen
    via: sit on
    when: u is seating and v is screen
    add: look at
