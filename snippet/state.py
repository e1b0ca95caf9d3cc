"""The layout of a batch of states: what the cost closures take in, and a pose as one row of it.

A batch is a float array of shape ``(B, F, N, 5)``: B states, F keyframes, N instances (every node id
of the snippet, in order of first appearance), and per instance the columns below. Characters use
``HEAD`` for θ_ch, the head yaw relative to the body (section 4.2); objects leave it at 0. ``Z`` is the
height of the instance's base (0 on the floor, a surface's height for an item on a table).
"""

from __future__ import annotations

import numpy as np

from snippet.model import CharacterPose, ObjectPose, Pose, wrap_angle

X, Y, Z, YAW, HEAD = range(5)
COLUMNS = 5


def pose_row(pose: Pose) -> np.ndarray:
    """A pose as one row ``(x, y, z, yaw, head)`` of a state (floats; an object's ``HEAD`` is 0).

    >>> pose_row(CharacterPose((1.0, 2.0, 0.0), 0.5, -0.25)).tolist(), pose_row(ObjectPose((0, 0, 0.75), 1.0)).tolist()
    ([1.0, 2.0, 0.0, 0.5, -0.25], [0.0, 0.0, 0.75, 1.0, 0.0])
    """
    row = np.zeros(COLUMNS)
    row[[X, Y, Z]] = pose.position
    row[YAW] = pose.yaw
    if isinstance(pose, CharacterPose):
        row[HEAD] = pose.head
    return row


def pose_from_row(row, character: bool) -> Pose:
    """The pose of one state row: a :class:`CharacterPose` for a ``character``, else an :class:`ObjectPose`;
    yaws wrapped into (-π, π].

    >>> pose_from_row(np.array([1.0, 2.0, 0.0, 7.0, 0.5]), character=False)
    ObjectPose(position=(1.0, 2.0, 0.0), orientation=0.7168146928204138)
    """
    position = (float(row[X]), float(row[Y]), float(row[Z]))
    if character:
        return CharacterPose(position, wrap_angle(float(row[YAW])), wrap_angle(float(row[HEAD])))
    return ObjectPose(position, wrap_angle(float(row[YAW])))
