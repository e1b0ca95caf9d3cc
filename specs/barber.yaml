# A barber shop (the paper's Fig. 8, "barber service"): a barber chair in front of a mirror station,
# waiting chairs, barbers and customers, scissors, combs, gel and capes.
# Units are metres and radians. Local frames: +x is an instance's forward direction, +y its left.
format: activity-snippets/spec
version: 1
venue: barber shop
description: Barber shop with a barber chair, a mirror station, waiting chairs, barbers and customers.

room:
  size: [6.0, 5.0]          # x and y extent, centred on the origin
  center: mirror            # the mirror station stands at the room's centre, facing +x; the chair is turned to it
  doors:                    # customers come in and leave through the shop door, in the middle of the south wall
    - {at: [0.0, -2.5], width: 1.0}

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
  barber: {kind: character, roles: [staff]}
  customer: {kind: character, roles: [guest]}

  barber chair:
    kind: furniture
    roles: [seating]
    footprint: {box: [0.55, 0.55]}
    bands:
      - {name: seat, from: 0.0, to: 0.55}
      - {name: back, from: 0.55, to: 1.15, footprint: {box: [0.08, 0.55]}, offset: [-0.235, 0.0]}
    seat: {height: 0.55}
    sides:
      # where a barber works: beside the sitter's shoulders and behind the chair (its rear half and its back),
      # not in front of it, where the sitter's legs are and where a barber would stand between the customer
      # and the mirror the customer looks into
      working: [[0.0, 0.275], [-0.275, 0.275], [-0.275, -0.275], [0.0, -0.275]]
  waiting chair:
    kind: furniture
    roles: [seating]
    footprint: {box: [0.45, 0.45]}
    bands:
      - {name: seat, from: 0.0, to: 0.45}
      - {name: back, from: 0.45, to: 0.9, footprint: {box: [0.06, 0.45]}, offset: [-0.2, 0.0]}
    seat: {height: 0.45}
  mirror:
    # a mirror station: a counter for the tools under a wall mirror; it faces the room (+x)
    kind: furniture
    roles: [surface, facing]
    footprint: {box: [0.4, 0.9]}
    bands:
      - {name: counter, from: 0.0, to: 0.9}
      - {name: glass, from: 0.9, to: 2.0, footprint: {box: [0.04, 0.9]}, offset: [-0.18, 0.0]}
    tops:
      counter: {height: 0.9}

  scissors: {kind: item, footprint: {box: [0.16, 0.06]}, bands: [{from: 0.0, to: 0.01}]}
  comb: {kind: item, footprint: {box: [0.18, 0.04]}, bands: [{from: 0.0, to: 0.01}]}
  gel: {kind: item, footprint: {circle: 0.04}, bands: [{from: 0.0, to: 0.12}]}
  cape: {kind: item, roles: [garment], footprint: {box: [0.3, 0.3]}, bands: [{from: 0.0, to: 0.03}]}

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
      # rules.regions turns v.position into v.head for a barber and a customer (section 6.1.1). Two torsos
      # (0.2 m each) keep their centres 0.4 m apart; an arm reaches 0.2 m further.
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
      # auxiliary (6.1.2): an object with a front that is looked at faces back (the mirror faces its user)
      - name: faces back
        kind: orientation
        auxiliary: true
        s: dot(v.forward, dir(v.position, u.position))
        when: v is facing and u is not seating
      # the same for the seat turned to the mirror (the implicit rule "the chair faces the mirror"): one term for
      # the whole snippet (furniture keeps its pose), against the barbers' edges to the chair in every keyframe,
      # so it weighs as much as several of them (as the kitchen's fixtures' placement does)
      - name: faces the seat
        kind: orientation
        auxiliary: true
        s: dot(v.forward, dir(v.position, u.position))
        when: v is facing and u is seating
        weight: 5
      # a seat turns to what its sitter watches (the implicit rule "the chair faces the mirror"): the 0.9 m
      # mirror station a metre away spans 25 degrees either way of its centre
      - name: the seat turns to it
        kind: orientation
        s: dot(u.forward, dir(u.position, v.position))
        when: u is seating
        tolerance: 25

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
      - name: within earshot
        kind: position
        D: 1.5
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

  wear:
    reverse: worn by
    when: u is character and v is garment
    templates:
      - kind: attachment      # a cape goes where its wearer goes
        parent: u
        anchor: position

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
  waiting: {self: true}
  cutting: {self: true}
  combing: {self: true}
  applying gel: {self: true}

rules:
  # Section 6.1.1: a mirror is used from its front (the glass is at its back)
  sides:
    - edges: [on the side of, next to]
      when: v is mirror
      side: front
    # a barber works at the barber chair's working side (see the barber chair), not at its front
    - edges: [on the side of, next to]
      when: u is barber and v is "barber chair"
      side: working
  # Section 6.1.1: a barber's contact with a customer reaches the customer's head
  regions:
    - edges: [in contact with]
      when: u is barber and v is customer
      point: head
  # where an unattached movable item may be bound
  surfaces:
    - when: u is item
      on: [mirror]

implicit:
  # Section 6.1.1: after a character puts an item down, or before it picks one up, it is near the item
  - name: just put down
    when: u is character and had(hold) and not has(hold) and not has("on the side of", any)
    add: in contact with
  - name: about to pick up
    when: u is character and will(hold) and not has(hold) and not has("on the side of", any)
    add: in contact with
  # the barber chair faces the mirror its customer looks into, itself, not only through the sitter
  - name: the chair faces the mirror
    via: sit on
    when: u is seating and v is mirror and has("look at")
    add: look at
