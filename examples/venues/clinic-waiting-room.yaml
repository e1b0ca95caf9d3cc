# A walk-in clinic's waiting room: a reception desk standing out from the wall with the receptionist behind
# it, waiting chairs along the walls, a low magazine table in the middle, clipboards and magazines. Patients
# come in through the street door, check in at the desk, fill in the form on a chair, and a nurse comes in
# through the treatment-room door to call them. Written from docs/spec-language.md alone (issue 14, Measure).
# Units are metres and radians; in every local frame +x is forward and +y is left.
format: activity-snippets/spec
version: 1
venue: walk-in clinic
description: Patients check in at the reception desk and wait on chairs along the walls until a nurse calls them.

room:
  size: [7.0, 5.0]                       # walls at x = +-3.5 and y = +-2.5
  center: reception desk                 # pinned at the centre, front (+x) to the street door's side
  doors:
    - {at: [3.5, -1.2], width: 1.0}      # the street door, in the right-hand wall, facing the desk's front
    - {at: [-3.5, 1.2], width: 0.9}      # the door to the treatment rooms, behind the receptionist

characters:
  footprint: {circle: 0.25}
  bands:
    - {name: legs, from: 0.0, to: 0.6, footprint: {circle: 0.14}, offset: [0.05, 0.0]}
    - {name: torso, from: 0.6, to: 1.45, footprint: {circle: 0.2}}
  head: {height: 1.6, offset: [0.05, 0.0]}
  hand: {height: 1.0, offset: [0.3, -0.15]}

nodes:
  receptionist: {kind: character, roles: [staff]}
  nurse: {kind: character, roles: [staff]}
  patient: {kind: character, roles: [visitor]}

  reception desk:
    kind: furniture
    roles: [surface, facing]
    footprint: {box: [0.7, 1.6]}         # front (+x) to the patients, back (-x) to the receptionist
    bands:
      - {name: body, from: 0.0, to: 0.75}
    tops:
      top: {height: 0.75}
  waiting chair:
    kind: furniture
    roles: [seating]
    footprint: {box: [0.5, 0.5]}
    bands:
      - {name: seat, from: 0.0, to: 0.45}
      - {name: back, from: 0.45, to: 0.9, footprint: {box: [0.06, 0.5]}, offset: [-0.22, 0.0]}
    seat: {height: 0.45}
  magazine table:
    kind: furniture
    roles: [surface]
    footprint: {box: [0.6, 1.0]}
    bands:
      - {name: top, from: 0.38, to: 0.42}
      - {name: legs, from: 0.0, to: 0.38, footprint: {box: [0.5, 0.9]}}
    tops:
      top: {height: 0.42}

  clipboard: {kind: item, footprint: {box: [0.32, 0.23]}, bands: [{from: 0.0, to: 0.02}]}
  magazine: {kind: item, stacks: true, footprint: {box: [0.28, 0.21]}, bands: [{from: 0.0, to: 0.01}]}

edges:
  on the side of:
    reverse: has at its side
    when: u is character and v is furniture
    templates:
      - kind: position
        D: 0.4
        d: dist(u.position, nearest(v.boundary, u.position))
      - kind: orientation
        s: dot(u.forward, -normal(v.boundary, u.position))
      # the side rules put u on the desk's back or front side, but "nearest point of a side" is also met at
      # the side's end, the desk's corner: keep u level with the middle 1 m of the 1.6 m desk
      - name: level with the desk
        kind: position
        D: 0.5
        d: norm((u.position - v.position) - dot(u.position - v.position, v.forward) * v.forward)
        when: v is "reception desk"

  in contact with:
    reverse: contacted by
    when: u is character
    templates:
      - kind: position
        D: 0.35
        d: dist(u.position, v.position)

  look at:
    reverse: looked at by
    when: u is character
    templates:
      - kind: orientation
        s: dot(u.head_forward, dir(u.head, v.position))

  talk to:
    reverse: talked to by
    when: u is character and v is character
    templates:
      - name: within earshot
        kind: position
        D: 1.6
        d: dist(u.position, v.position)
      - name: head to them
        kind: orientation
        s: dot(u.head_forward, dir(u.head, v.head))
      - name: body to them                 # the body turns too, loosely
        kind: orientation
        s: dot(u.forward, dir(u.position, v.position))
        weight: 0.5
        tolerance: 45

  call:                                  # the nurse calls a patient: from the door side, a step or two away
    reverse: called by
    when: u is nurse and v is patient
    templates:
      - name: a few steps away
        kind: position
        D: 2.5
        d: dist(u.position, v.position)
      - name: faces the patient
        kind: orientation
        s: dot(u.forward, dir(u.position, v.position))

  sit on:
    reverse: sat on by
    when: u is character and v is seating
    templates:
      - {kind: attachment, parent: v, anchor: seat}
      - {kind: orientation, auxiliary: true, s: "dot(u.forward, v.forward)"}

  hold:
    reverse: held by
    when: u is character and v is item
    templates:
      - {kind: attachment, parent: u, anchor: hand}

  above:
    reverse: below
    when: u is item and v is surface
    templates:
      - {kind: attachment, parent: v, anchor: top, free: true}
      - {kind: position, D: 0.0, d: "overhang(u.footprint, v.top)"}

  standing: {self: true}
  sitting: {self: true}
  walking: {self: true}
  writing: {self: true}
  reading: {self: true}

rules:
  sides:
    - edges: [on the side of]
      when: u is staff and v is "reception desk"
      side: back
    - edges: [on the side of]
      when: u is visitor and v is "reception desk"
      side: front
  surfaces:
    - when: u is clipboard
      on: [reception desk]
    - when: u is magazine
      on: [magazine table]

descriptions:
  - name: writing needs a clipboard
    links: [hold]
    role: parent
    when: writing
    at least: 1
    except: [magazine]
  - name: reading needs a magazine
    links: [hold]
    role: parent
    when: reading
    at least: 1
    except: [clipboard]

implicit:
  - name: just put down
    when: u is character and had(hold) and not has(hold)
    add: in contact with
  - name: about to pick up
    when: u is character and will(hold) and not has(hold)
    add: in contact with
  # a seated patient's chair needs no edge of its own: the placement rule below lines it up on a wall

placement:
  - name: chairs along the walls
    when: u is "waiting chair"
    templates:
      - name: back to a wall
        kind: position
        D: 0.0
        d: dist(u.side(back), walls)
        weight: 5
      - name: facing the room
        kind: orientation
        s: dot(u.forward, -normal(walls, u.position))
      - name: within the room
        kind: position
        D: 0.0
        d: overhang(u.footprint, room)
  # The desk is pinned by room.center. A rule "its back 0.9 m from a wall, facing the room"
  # (abs(dist(u.side(back), walls) - 0.9), dot(u.forward, -normal(walls, u.position)), tolerance 2) was met
  # by a corner of the desk 0.9 m from a wall with the desk at 37-126 degrees in all three seeds: a distance
  # between two shapes is their shortest distance, so a corner satisfies it, and the solver's wall moves only
  # propose flush places. (Any such rule would also unpin it: see the cocktail bar's notes.)
  - name: table in the middle
    when: u is "magazine table"
    templates:
      - name: clear of the walls                 # at least 1 m of floor between it and any wall
        kind: position
        D: 0.0
        d: max(1.0 - dist(u.footprint, walls), 0)
        weight: 3
      - name: square                             # cos 4a: 1 at every quarter turn to the nearest wall
        kind: orientation
        s: 2 * (2 * dot(u.forward, normal(walls, u.position)) ^ 2 - 1) ^ 2 - 1
