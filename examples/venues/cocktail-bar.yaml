# A cocktail bar: a back bar of bottles against a wall, the bar counter parallel to it with a working
# aisle for the bartender between them, bar stools along the counter's front, glasses, bottles and a
# shaker. Guests come in through the door, take a stool (or stand) at the counter and order; the bartender
# takes a bottle from the back bar, mixes, and sets the drink on the counter. Written from
# docs/spec-language.md alone (issue 14, Measure). Metres and radians; +x forward, +y left in local frames.
format: activity-snippets/spec
version: 1
venue: cocktail bar
description: Guests order drinks at a bar counter with stools; the bartender mixes them from the back bar.

room:                                  # a narrow bar: the counter runs along the room's length
  size: [3.5, 6.0]                       # walls at x = +-1.75 and y = +-3: the back bar's back at x = -1.75
  center: bar counter                    # fixed at the centre, front (+x) to the guests' side
  doors:
    - {at: [1.1, -3.0], width: 0.9}      # the street door, in the end wall on the guests' side

characters:
  footprint: {circle: 0.25}
  bands:
    - {name: legs, from: 0.0, to: 0.6, footprint: {circle: 0.14}, offset: [0.05, 0.0]}
    - {name: torso, from: 0.6, to: 1.45, footprint: {circle: 0.2}}
  head: {height: 1.6, offset: [0.05, 0.0]}
  hand: {height: 1.0, offset: [0.3, -0.15]}

nodes:
  bartender: {kind: character, roles: [staff]}
  guest: {kind: character, roles: [patron]}

  back bar:                              # a cabinet of bottles, back to the wall
    kind: furniture
    roles: [surface]
    footprint: {box: [0.45, 2.4]}
    bands:
      - {name: cabinet, from: 0.0, to: 0.95}
      - {name: shelves, from: 0.95, to: 2.0, footprint: {box: [0.2, 2.4]}, offset: [-0.12, 0.0]}
    tops:
      top: {height: 0.95}
  bar counter:                           # a solid front with a 0.2 m overhang of the top for the knees
    kind: furniture
    roles: [surface]
    footprint: {box: [0.6, 2.8]}         # front (+x) to the guests, back (-x) to the bartender
    bands:
      - {name: body, from: 0.0, to: 1.0, footprint: {box: [0.4, 2.8]}, offset: [-0.1, 0.0]}
      - {name: top, from: 1.0, to: 1.08}
    tops:
      top: {height: 1.08}
  bar stool:
    kind: furniture
    roles: [seating]
    footprint: {circle: 0.19}
    bands:
      - {name: seat, from: 0.0, to: 0.75}
    seat: {height: 0.75}

  cocktail glass: {kind: item, roles: [glassware], footprint: {circle: 0.045}, bands: [{from: 0.0, to: 0.16}]}
  bottle: {kind: item, footprint: {circle: 0.045}, bands: [{from: 0.0, to: 0.32}]}
  shaker: {kind: item, footprint: {circle: 0.05}, bands: [{from: 0.0, to: 0.22}]}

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
      # not at the counter's end (the nearest point of its side may be the corner): level with its middle
      - name: level with the counter
        kind: position
        D: 1.1
        d: norm((u.position - v.position) - dot(u.position - v.position, v.forward) * v.forward)
        when: v is "bar counter"

  at the front of:                       # a stool's seat edge within 12 cm of the counter's front
    reverse: has in front
    when: u is "bar stool" and v is "bar counter"
    templates:
      - name: close to the front
        kind: position
        D: 0.12
        d: dist(u.footprint, v.side(front))
      - name: not under the counter       # its centre at least 0.25 m out from the front line
        kind: position
        D: 0.0
        d: max(0.25 - dist(u.position, v.boundary), 0)
        weight: 2
      - name: along the front             # level with the counter, not past its ends
        kind: position
        D: 1.2
        d: norm((u.position - v.position) - dot(u.position - v.position, v.forward) * v.forward)

  behind:                                # the counter's back faces the back bar across a 1 m aisle
    reverse: in front of
    when: u is "bar counter" and v is "back bar"
    templates:
      - name: aisle
        kind: position
        D: 0.1
        d: abs(dist(u.side(back), v.side(front)) - 1.0)
        weight: 5
      - name: parallel
        kind: orientation
        s: dot(u.forward, v.forward)
        weight: 3
        tolerance: 2
      - name: centred                    # dist between the two sides is also met with the back bar slid
        kind: position                   # past the counter's end: keep their centres level
        D: 0.2
        d: norm((u.position - v.position) - dot(u.position - v.position, u.forward) * u.forward)
        weight: 3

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
      - name: within earshot             # across the 0.6 m counter
        kind: position
        D: 1.5
        d: dist(u.position, v.position)
      - name: head to them
        kind: orientation
        s: dot(u.head_forward, dir(u.head, v.head))
      - name: body to them
        kind: orientation
        s: dot(u.forward, dir(u.position, v.position))
        weight: 0.5
        tolerance: 45

  serve:
    reverse: served by
    when: u is staff and v is patron
    templates:
      - name: across the counter
        kind: position
        D: 1.5
        d: dist(u.position, v.position)
      - name: faces the guest
        kind: orientation
        s: dot(u.forward, dir(u.position, v.position))
        weight: 0.5

  sit on:
    reverse: sat on by
    when: u is character and v is seating
    templates:
      - {kind: attachment, parent: v, anchor: seat}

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
  pouring: {self: true}
  shaking: {self: true}
  drinking: {self: true}

rules:
  sides:
    - edges: [on the side of]
      when: u is staff and v is "bar counter"
      side: back
    - edges: [on the side of]
      when: u is patron and v is "bar counter"
      side: front
    - edges: [on the side of]
      when: u is staff and v is "back bar"
      side: front
  surfaces:
    - when: u is bottle
      on: [back bar, bar counter]
    - when: u is shaker
      on: [back bar, bar counter]
    - when: u is glassware
      on: [bar counter, back bar]

descriptions:
  - name: pouring needs a bottle or the shaker
    links: [hold]
    role: parent
    when: pouring
    at least: 1
    except: [glassware]
  - name: shaking needs a shaker
    links: [hold]
    role: parent
    when: shaking
    at least: 1
    except: [bottle, glassware]
  - name: drinking needs a glass
    links: [hold]
    role: parent
    when: drinking
    at least: 1
    except: [bottle, shaker]

implicit:
  - name: just put down
    when: u is character and had(hold) and not has(hold)
    add: in contact with
  - name: about to pick up
    when: u is character and will(hold) and not has(hold)
    add: in contact with
  # every stool stands at the counter's front, occupied or not, and the counter keeps its aisle to the back
  # bar, in every keyframe, without the generator having to draw those edges
  - name: stools line the counter
    when: u is "bar stool" and v is "bar counter"
    add: at the front of
  - name: the aisle behind the counter
    when: u is "bar counter" and v is "back bar"
    add: behind
  # (a round stool has no front to turn, so the sitter's own 'on the side of' turns the sitter; the
  # restaurant's "the seat faces the table" rule is not needed here)

placement:
  # The back bar's place follows from the counter (pinned at the centre) and the "behind" edge: 1 m of aisle,
  # parallel, centred - which with the 3.5 m room puts its back on the wall at x = -1.75. A "back to a wall"
  # rule (dist(u.side(back), walls)) could not say WHICH wall: the solver put it flush against the end wall
  # in 2 of 3 seeds (y = 2.7, facing -y), a local minimum the per-keyframe "behind" costs never left.
  - name: back bar in the room
    when: u is "back bar"
    templates:
      - name: within the room
        kind: position
        D: 0.0
        d: overhang(u.footprint, room)
        weight: 10
  # (no placement rule for the counter: room.center pins it, and an instance with a constraint that names
  # `room` or `walls` is not pinned - a "square to the room" rule here silently undid room.center)
  # Without this rule the solver pins the first furniture instance of a keyframe file at the room's centre
  # (spec-language.md, File layout) - and the generator often writes a stool first, so the whole bar was laid
  # out around a stool at (0, 0). A constraint that names `room` frees an instance from that pin.
  - name: stools in the room
    when: u is "bar stool"
    templates:
      - name: within the room
        kind: position
        D: 0.0
        d: overhang(u.footprint, room)
