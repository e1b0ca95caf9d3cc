# A hospital bay: a bed with its head to the wall, a bedside cabinet, an over-bed table whose top reaches over
# the patient, a visitor's chair. A patient lies in the bed, a nurse comes to the bedside on her rounds, a
# visitor sits by; the patient gets up and lies down again.
# The venue of docs/spec-language.md's "Lying down" (issue 14). Units are metres and radians; in every local
# frame +x is forward and +y is left.
format: activity-snippets/spec
version: 1
venue: hospital bay
description: A patient lies in bed; a nurse comes to the bedside, a visitor sits by.

room:
  size: [5.0, 4.0]                       # walls at x = +-2.5 and y = +-2
  doors:
    - {at: [2.5, -1.2], width: 1.0}      # to the ward's corridor

characters:
  footprint: {circle: 0.25}
  bands:
    - {name: legs, from: 0.0, to: 0.6, footprint: {circle: 0.14}, offset: [0.05, 0.0]}
    - {name: torso, from: 0.6, to: 1.45, footprint: {circle: 0.2}}
  head: {height: 1.6, offset: [0.05, 0.0]}
  hand: {height: 1.0, offset: [0.3, -0.15]}
  lying: {length: 1.75, width: 0.5, depth: 0.25}   # the body lying on its back, head to foot

nodes:
  nurse: {kind: character, roles: [staff]}
  patient: {kind: character}
  visitor: {kind: character}

  bed:
    kind: furniture
    footprint: {box: [2.1, 1.0]}         # its head end at the back (-x), against the wall
    bands:
      - {name: frame, from: 0.0, to: 0.55}                                          # frame and mattress
      - {name: headboard, from: 0.55, to: 1.0, footprint: {box: [0.06, 1.0]}, offset: [-1.02, 0.0]}
    lie: {height: 0.55, offset: [0.06, 0.0], head: back}   # the body's centre; the head towards the headboard
  bedside cabinet:
    kind: furniture
    roles: [surface]
    footprint: {box: [0.45, 0.45]}
    bands:
      - {name: body, from: 0.0, to: 0.8}
    tops:
      top: {height: 0.8}
  over-bed table:                        # its top reaches across the bed over the lying body, its pedestal beside it
    kind: furniture
    roles: [surface]
    footprint: {box: [0.45, 0.75]}
    bands:
      - {name: top, from: 0.85, to: 0.9}
      - {name: pedestal, from: 0.0, to: 0.85, footprint: {box: [0.45, 0.08]}, offset: [0.0, -0.335]}
    tops:
      top: {height: 0.9}
  chair:
    kind: furniture
    roles: [seating]
    footprint: {box: [0.5, 0.5]}
    bands:
      - {name: seat, from: 0.0, to: 0.45}
      - {name: back, from: 0.45, to: 0.9, footprint: {box: [0.06, 0.5]}, offset: [-0.22, 0.0]}
    seat: {height: 0.45}

  cup: {kind: item, footprint: {circle: 0.04}, bands: [{from: 0.0, to: 0.1}]}
  chart: {kind: item, footprint: {box: [0.32, 0.23]}, bands: [{from: 0.0, to: 0.02}]}

edges:
  lie on:
    description: a character lies on a bed, along it, the head at its head end
    reverse: lain on by
    when: u is character and v is bed
    templates:
      - {kind: attachment, parent: v, anchor: lie}

  sit on:
    reverse: sat on by
    when: u is character and v is seating
    templates:
      - {kind: attachment, parent: v, anchor: seat}
      - {kind: orientation, s: "dot(u.forward, v.forward)", auxiliary: true}

  at the bedside:                          # beside the bed's long side, level with the body, facing it
    reverse: has at the bedside
    when: u is character and v is bed
    templates:
      - name: beside it
        kind: position
        D: 0.4
        d: dist(u.position, nearest(v.boundary, u.position))
      - name: level with the body          # not at the head or the foot: within 0.5 m of the middle
        kind: position
        D: 0.5
        d: abs(along(u.position - v.position, v.forward))
      - name: facing the bed
        kind: orientation
        s: dot(u.forward, -normal(v.boundary, u.position))

  over:                                    # the over-bed table across the bed, level with the body
    reverse: has over it
    when: u is "over-bed table" and v is bed
    templates:
      - name: level with the body
        kind: position
        D: 0.25
        d: abs(along(u.position - v.lie, v.forward))
      - name: its top over the bed       # its middle 0.25 m from the bed's: the pedestal (0.335 m to its side)
        kind: position                   # just clear of the 1 m bed's side, the top over the body
        D: 0.03
        d: abs(across(u.position - v.position, v.forward) - 0.25)
      - name: across the bed
        kind: orientation
        s: abs(dot(u.forward, v.forward))
        tolerance: 5

  beside:                                  # a piece of furniture at another's side (the chair by the bed)
    reverse: has beside it
    when: u is furniture and v is furniture
    templates:
      - name: close
        kind: position
        D: 0.3
        d: dist(u.footprint, v.footprint)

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

  look at:
    reverse: looked at by
    when: u is character
    templates:
      - kind: orientation
        s: dot(u.head_forward, dir(u.head, v.position))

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

  lying: {self: true}
  sitting: {self: true}
  standing: {self: true}
  walking: {self: true}

rules:
  surfaces:
    - when: u is item
      on: [bedside cabinet, over-bed table]

placement:
  - name: in the room                      # all of every piece inside the room: the walls hold the layout, and no
    when: u is furniture                   # piece is pinned at the room's centre
    templates:
      - name: within the room
        kind: position
        D: 0.0
        d: overhang(u.footprint, room)
  - name: room around the bed              # a walkway 1 m wide along both long sides: 1.5 m out from the middle
    when: u is bed                         # of the 1 m wide bed is still in the room
    templates:
      - name: walkway on the left
        kind: position
        D: 0.0
        d: dist(u.position + 1.5 * normal(u.side(left), u.position), room)
      - name: walkway on the right
        kind: position
        D: 0.0
        d: dist(u.position + 1.5 * normal(u.side(right), u.position), room)
  - name: head to the wall                 # the bed's head end and the cabinet's back against the wall across
    when: u is bed or u is "bedside cabinet"   # the room from the door (a bed's head in the doorway would block it)
    templates:
      - name: back to the wall
        kind: position
        D: 0.0
        d: dist(u.side(back), west_wall)
        weight: 5
      - name: facing the room
        kind: orientation
        s: dot(u.forward, -normal(west_wall, u.position))
