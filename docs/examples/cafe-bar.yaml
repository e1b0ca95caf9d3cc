# A café bar: a bartender behind a counter, customers on bar stools in front of it, glasses.
# The worked example of docs/spec-language.md. Units are metres and radians; in every local frame
# +x is forward and +y is left.
format: activity-snippets/spec
version: 1
venue: cafe bar
description: A bar counter with stools in front; the bartender serves drinks from behind it.

room:
  size: [6.0, 4.0]            # x and y extent, centred on the origin
  center: bar counter         # the furniture fixed at the room's centre

characters:                   # shared by every character category
  footprint: {circle: 0.25}
  bands:
    - {name: legs, from: 0.0, to: 0.6, footprint: {circle: 0.14}, offset: [0.05, 0.0]}
    - {name: torso, from: 0.6, to: 1.45, footprint: {circle: 0.2}}
  head: {height: 1.6, offset: [0.05, 0.0]}
  hand: {height: 1.0, offset: [0.3, -0.15]}

nodes:
  bartender: {kind: character, roles: [staff]}
  customer: {kind: character, roles: [guest]}

  bar counter:
    kind: furniture
    roles: [surface]
    footprint: {box: [0.6, 2.4]}              # 0.6 deep (x), 2.4 long (y): front is +x, back is -x
    bands:
      - {name: body, from: 0.0, to: 1.05}     # solid to the top: no legs fit under it
    tops:
      top: {height: 1.05}
  bar stool:
    kind: furniture
    roles: [seating]
    footprint: {circle: 0.2}
    bands:
      - {name: seat, from: 0.0, to: 0.75}
    seat: {height: 0.75}

  glass: {kind: item, footprint: {circle: 0.04}, bands: [{from: 0.0, to: 0.15}]}

edges:
  on the side of:
    reverse: has at its side
    templates:
      # the nearest point of the furniture's boundary; rules.sides narrows it to one side
      - kind: position
        D: 0.4
        d: dist(u.position, nearest(v.boundary, u.position))
        when: v is furniture
      - kind: position
        D: 0.4
        d: dist(u.position, v.position)
        when: v is not furniture
      # face the furniture: against the boundary's outward normal at the nearest point
      - kind: orientation
        s: dot(u.forward, -normal(v.boundary, u.position))
        when: u is character and v is furniture

  in contact with:
    reverse: contacted by
    templates:
      - kind: position
        D: 0.3
        d: dist(u.position, v.position)

  look at:
    reverse: looked at by
    when: u is character
    templates:
      - kind: orientation
        s: dot(u.head_forward, dir(u.head, v.position))

  serve:
    reverse: served by
    when: u is staff and v is guest
    templates:
      - name: across the counter          # close enough to hand a drink over the counter
        kind: position
        D: 1.6
        d: dist(u.position, v.position)
      - name: faces the guest
        kind: orientation
        s: dot(u.forward, dir(u.position, v.position))
        weight: 0.5

  sit on:
    reverse: sat on by
    when: u is character and v is seating
    templates:
      - kind: attachment                  # the sitter is merged with the stool
        parent: v
        anchor: seat
      - kind: orientation                 # auxiliary: a sitter faces the way the stool faces
        auxiliary: true
        s: dot(u.forward, v.forward)

  hold:
    reverse: held by
    when: u is character and v is item
    templates:
      - kind: attachment                  # a held glass follows the holder's hand
        parent: u
        anchor: hand

  above:
    reverse: below
    when: u is item and v is surface
    templates:
      - kind: attachment                  # the glass slides freely on the counter top
        parent: v
        anchor: top
        free: true
      - kind: position
        D: 0.0
        d: dist(u.position, v.top)

  # statuses: self edges, animation labels only
  standing: {self: true}
  sitting: {self: true}
  walking: {self: true}
  pouring: {self: true}
  drinking: {self: true}

rules:
  sides:                                  # which side of the counter each role stands at
    - edges: [on the side of]
      when: u is staff and v is "bar counter"
      side: back
    - edges: [on the side of]
      when: u is guest and v is "bar counter"
      side: front
  surfaces:                               # where a glass nobody holds may rest
    - when: u is glass
      on: [bar counter]

implicit:
  # after a character puts a glass down, or before it picks one up, it is near the glass
  - name: just put down
    when: u is character and had(hold) and not has(hold)
    add: in contact with
  - name: about to pick up
    when: u is character and will(hold) and not has(hold)
    add: in contact with
