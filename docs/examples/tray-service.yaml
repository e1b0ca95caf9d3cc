# The restaurant (specs/restaurant.yaml) with a serving tray: a waiter carries three glasses on it and sets it
# down on a table, the glasses riding on its top. The worked example of "On an item's top: a tray, a plate" in
# docs/spec-language.md.
format: activity-snippets/spec
version: 1
venue: restaurant with trays
description: The restaurant's tables, chairs, people and edges, and a tray that glasses travel on.
extends: ../../specs/restaurant.yaml

nodes:
  tray:
    kind: item
    footprint: {box: [0.36, 0.5]}
    bands: [{from: 0.0, to: 0.02}]
    tops:
      top: {height: 0.02, capacity: 3}     # three glasses at most, each with all of its foot on the tray

edges:
  on the tray:
    reverse: carries
    when: u is "wine glass" and v is tray
    templates:
      - {kind: attachment, parent: v, anchor: top, top: top}     # on the tray's top, where the tray goes
      - name: all of it on the tray
        kind: position
        D: 0.0
        d: overhang(u.footprint, v.top(top))
