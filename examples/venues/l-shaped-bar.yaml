# The cocktail bar with a lounge wing: an L-shaped room (issue 14: a room that is not a rectangle). The bar
# keeps its counter, back bar, stools and people (extends); its floor is the outline's polygon, the narrow
# bar (x from -1.75 to 1.75) with a wing to the east at its north end, so that the room's bounding box is
# 5.5 x 6 m and its south-east quarter, the notch, is outside. Every footprint stays inside the L (the spec's
# own placement rule for an outline), walkers come in and leave through the street door.
format: activity-snippets/spec
version: 1
venue: cocktail bar
extends: cocktail-bar.yaml
description: The cocktail bar with a lounge wing to the north-east; an L-shaped room.

room:                                  # by key: the outline replaces the bar's size; its center and door stay
  outline:                             # counter-clockwise (either way round will do); the origin inside
    - [-1.75, -3.0]
    - [1.75, -3.0]                     # the street door's wall, south
    - [1.75, 0.5]                      # the bar's east wall up to the wing
    - [3.75, 0.5]                      # the wing's south wall, facing the notch: a second south wall
    - [3.75, 3.0]
    - [-1.75, 3.0]

placement:
  - name: against the west wall        # the back bar's back on the west wall, level with the counter (y = 0)
    when: u is "back bar"
    templates:
      - name: back on the west wall
        kind: position
        D: 0.0
        d: dist(u.side(back), west_wall)
        weight: 5
      - name: level with the counter
        kind: position
        D: 0.05
        d: abs(y(u.position))
        weight: 3
