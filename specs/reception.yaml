# A front desk reception (the paper's Fig. 8): a receptionist behind a desk, customers and the staff who
# guide them in front of it, bags and documents on the desk's two top surfaces.
# Units are metres and radians. Local frames: +x is an instance's forward direction, +y its left.
format: activity-snippets/spec
version: 1
venue: reception
description: Front desk reception with a receptionist, customers, a guiding waiter, bags and documents.

room:
  size: [8.0, 6.0]          # x and y extent, centred on the origin
  center: desk              # the furniture category fixed at the room's centre
  doors:                    # guests come in from the street through the front door, in the middle of the south wall
    - {at: [0.0, -3], width: 1.0}

# Geometry shared by every character category (each may override any part).
characters:
  footprint: {circle: 0.25}             # the bounding circle of the coarse 2D stage
  bands:                                # colliders of the fine 3D stage
    - {name: legs, from: 0.0, to: 0.6, footprint: {circle: 0.14}, offset: [0.05, 0.0]}
    - {name: torso, from: 0.6, to: 1.45, footprint: {circle: 0.2}}
  head: {height: 1.6, offset: [0.05, 0.0]}
  hands:                                # held items go to the first free hand: right, then left
    # at 1.15 m, over the 1.1 m counter: a guest at the desk holds a form or a bag above it, not in it
    - {height: 1.15, offset: [0.3, -0.15]}
    - {height: 1.15, offset: [0.3, 0.15]}

nodes:
  receptionist: {kind: character, roles: [staff]}
  customer: {kind: character, roles: [guest]}
  waiter: {kind: character, roles: [staff, guide]}    # guides a customer to the desk, then leaves

  desk:
    kind: furniture
    roles: [surface]
    produces: [documents]     # the receptionist's forms come out of the desk (the evaluation's causality sources)
    # 0.8 m deep, 2 m wide. The customer side is the front (+x), the receptionist side the back (-x).
    footprint: {box: [0.8, 2.0]}
    bands:
      # the customer-side counter rises to the upper surface
      - {name: counter, from: 0.0, to: 1.1, footprint: {box: [0.3, 2.0]}, offset: [0.25, 0.0]}
      # the receptionist's worktop, with free space under it: legs fit
      - {name: worktop, from: 0.72, to: 0.75, footprint: {box: [0.5, 2.0]}, offset: [-0.15, 0.0]}
    tops:
      # two top surfaces (section 6.2.1): the upper one is reachable from the front, the lower from the back
      upper: {height: 1.1, footprint: {box: [0.3, 2.0]}, offset: [0.25, 0.0]}
      lower: {height: 0.75, footprint: {box: [0.5, 2.0]}, offset: [-0.15, 0.0]}
    sides:
      front: [[0.4, -1.0], [0.4, 1.0]]     # where customers and guides stand
      back: [[-0.4, 1.0], [-0.4, -1.0]]    # where the receptionist stands

  bag: {kind: item, footprint: {box: [0.35, 0.15]}, bands: [{from: 0.0, to: 0.3}]}
  documents: {kind: item, roles: [facing], footprint: {box: [0.3, 0.21]}, bands: [{from: 0.0, to: 0.01}]}

edges:
  on the side of:
    reverse: has at its side
    templates:
      # Section 6.1.1: the nearest point on the furniture's boundary; rules.sides narrows it to the
      # desk's back side for the receptionist and to its front side for everybody else
      - name: near the furniture
        kind: position
        D: 0.4
        d: dist(u.position, nearest(v.boundary, u.position))
        when: v is furniture and not (u is character and v is desk)
      # A desk is served across its front or back, not round its ends. Beyond an end of the side, u's
      # offset from the nearest side point has a part along the desk (square to v.forward); it counts three
      # times more, so u stays within 0.1 m of the side's span. Between the ends that part is zero and
      # this is the template above.
      - name: across the desk
        kind: position
        D: 0.4
        d: >-
          dist(u.position, nearest(v.boundary, u.position))
          + 3 * across(u.position - nearest(v.boundary, u.position), v.forward)
        when: u is character and v is desk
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
      # within reach: v's footprint no further than 0.5 m from u. Section 6.1.1's default is 0.3 m, but
      # across this desk nobody reaches that: the torsos keep 0.2 m off the counter and the worktop, so a
      # customer stands at least 0.6 m in front of the desk's middle and the receptionist 0.6 m behind it,
      # and a form slid across between them (contacted by one, then the other, resting where it lies) is
      # never within 0.3 m of both. Leaning over a counter, an arm reaches about 0.5 m past the body.
      - name: reach
        kind: position
        D: 0.5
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
      # auxiliary (6.1.2): an object with a front that is looked at faces back
      - name: faces back
        kind: orientation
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
        when: u is character and v is character   # nobody sits here
        tolerance: 60
      # across the desk: 0.8 m of desk plus a body on each side
      - name: within earshot
        kind: position
        D: 1.6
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
      # on either top surface of the desk: which one follows from the item's other constraints (a
      # customer's bag is reachable from the front, so it lands on the upper surface; section 6.2.1)
      - name: on a top surface
        kind: position
        D: 0.0
        d: min(overhang(u.footprint, v.top(upper)), overhang(u.footprint, v.top(lower)))

  under:
    reverse: has under it
    description: an item on the floor under a furniture (the receptionist's bag under the desk)
    when: u is item and v is furniture
    templates:
      - kind: attachment      # on the floor within the parent's footprint, clear of its bands there
        parent: v
        anchor: under
      - name: under it        # and all of it is there (the attachment keeps it on the floor the desk stands on)
        kind: position
        D: 0.0
        d: overhang(u.footprint, v.footprint)

  # statuses: self edges, used for animation labels only
  walking: {self: true}
  standing: {self: true}
  greeting: {self: true}
  waiting: {self: true}
  writing: {self: true}

rules:
  # Section 6.1.1: which side of the desk a character's nearest point lies on (first match wins)
  sides:
    - edges: [on the side of, next to]
      when: u is receptionist and v is desk
      side: back
    - edges: [on the side of, next to]
      when: u is character and v is desk
      side: front
  # which point of v a contact reaches
  regions: []
  # where an unattached movable item may be bound
  surfaces:
    # a guest's bag lies on the counter's upper top, on the guest's side: the receptionist's worktop behind it
    # is where the forms are written, out of a guest's reach from the front (a guest would have to walk round
    # the desk to fetch the bag)
    - when: u is bag
      on: [desk]
      tops: [upper]
    - when: u is item
      on: [desk]

implicit:
  # Section 6.1.1: after a character puts an item down, or before it picks one up, it is near the item; not
  # when somebody else holds it in that keyframe: the receptionist handed the form to the guest (or is about
  # to), it was never put down, and across the 0.8 m desk neither reaches the other's hand
  - name: just put down
    when: u is character and had(hold) and not has(hold) and not has(hold, others)
    add: in contact with
  - name: about to pick up
    when: u is character and will(hold) and not has(hold) and not has(hold, others)
    add: in contact with
