# A café terrace: the café bar of docs/examples/cafe-bar.yaml (its counter, stools, people, edges and rules)
# in a larger room with a door, and high tables a glass may stand on. The worked example of "Sharing a venue's
# geometry: extends" in docs/spec-language.md.
format: activity-snippets/spec
version: 1
venue: cafe terrace                   # the spec's own: a keyframe file names this venue
description: The café bar's counter and stools, with high tables, in a room with a door.
extends: cafe-bar.yaml                # relative to this file's folder

room:                                 # by key: size replaces the bar's, its center (the bar counter) stays
  size: [8.0, 5.0]
  doors: [{at: [0.0, -2.5], width: 1.0}]

nodes:                                # by key: a new category, after the bar's
  high table:
    kind: furniture
    roles: [surface]                  # the bar's 'above' edge applies: v is surface
    footprint: {circle: 0.35}
    bands:
      - {name: top, from: 1.0, to: 1.05}
      - {name: leg, from: 0.0, to: 1.0, footprint: {circle: 0.05}}
    tops:
      top: {height: 1.05}

edges:                                # by name: a new edge category, after the bar's
  keeps clear of:                     # a relation that must not hold: u is not next to v
    reverse: kept clear of by
    when: u is character and v is furniture
    templates:
      - name: clear
        kind: position
        D: 0.6
        d: dist(u.position, v.boundary)   # 0 inside the footprint
        at least: true                    # met while d >= D: at least 0.6 m from its edge

rules:
  surfaces:                           # its own first: this rule decides before the bar's (on: [bar counter])
    - when: u is glass
      on: [bar counter, high table]
