"""The layout of a batch of states: what the cost closures take in.

A batch is a float array of shape ``(B, F, N, 5)``: B states, F keyframes, N instances (every node id
of the snippet, in order of first appearance), and per instance the columns below. Characters use
``HEAD`` for θ_ch, the head yaw relative to the body (section 4.2); objects leave it at 0. ``Z`` is the
height of the instance's base (0 on the floor, a surface's height for an item on a table).
"""

X, Y, Z, YAW, HEAD = range(5)
COLUMNS = 5
