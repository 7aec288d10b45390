"""Anatomical ranges of the axis-angle components of each SMPL joint (radians).

SMPL axes with the figure facing +z, y up: for the hips, −x swings the leg forward (flexion) and
+z/−z spreads the left/right leg; +x bends the knees; +x bends the spine forward; for the
shoulders, −z/+z lowers the left/right arm from the T-pose and −y/+y swings it forward; −y/+y
bends the left/right elbow. The ranges are generous human limits for small to moderate
rotations (componentwise), used to keep the motion library plausible.
"""

import numpy as np

from ngif_train.body.smpl_tree import JOINT_NAMES

_LIMITS: dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = {
    "pelvis": ((-0.6, 0.9), (-np.pi, np.pi), (-0.5, 0.5)),
    "left_hip": ((-1.9, 0.6), (-0.7, 0.7), (-0.3, 0.9)),
    "right_hip": ((-1.9, 0.6), (-0.7, 0.7), (-0.9, 0.3)),
    "spine1": ((-0.3, 0.6), (-0.4, 0.4), (-0.3, 0.3)),
    "left_knee": ((0.0, 2.3), (-0.2, 0.2), (-0.1, 0.1)),
    "right_knee": ((0.0, 2.3), (-0.2, 0.2), (-0.1, 0.1)),
    "spine2": ((-0.3, 0.5), (-0.4, 0.4), (-0.3, 0.3)),
    "left_ankle": ((-0.7, 0.6), (-0.3, 0.3), (-0.3, 0.3)),
    "right_ankle": ((-0.7, 0.6), (-0.3, 0.3), (-0.3, 0.3)),
    "spine3": ((-0.3, 0.5), (-0.4, 0.4), (-0.3, 0.3)),
    "left_foot": ((-0.4, 0.4), (-0.1, 0.1), (-0.1, 0.1)),
    "right_foot": ((-0.4, 0.4), (-0.1, 0.1), (-0.1, 0.1)),
    "neck": ((-0.5, 0.6), (-0.7, 0.7), (-0.4, 0.4)),
    "left_collar": ((-0.3, 0.3), (-0.3, 0.3), (-0.3, 0.4)),
    "right_collar": ((-0.3, 0.3), (-0.3, 0.3), (-0.4, 0.3)),
    "head": ((-0.5, 0.5), (-0.6, 0.6), (-0.4, 0.4)),
    "left_shoulder": ((-1.2, 1.2), (-1.6, 0.8), (-1.5, 2.0)),
    "right_shoulder": ((-1.2, 1.2), (-0.8, 1.6), (-2.0, 1.5)),
    "left_elbow": ((-0.3, 0.3), (-2.4, 0.0), (-0.3, 0.3)),
    "right_elbow": ((-0.3, 0.3), (0.0, 2.4), (-0.3, 0.3)),
    "left_wrist": ((-0.8, 0.8), (-0.5, 0.5), (-0.8, 0.8)),
    "right_wrist": ((-0.8, 0.8), (-0.5, 0.5), (-0.8, 0.8)),
    "left_hand": ((-0.3, 0.3), (-0.3, 0.3), (-0.3, 0.3)),
    "right_hand": ((-0.3, 0.3), (-0.3, 0.3), (-0.3, 0.3)),
}

# (24, 3, 2): lower and upper bound of each axis-angle component, SMPL joint order.
JOINT_LIMITS = np.array([_LIMITS[name] for name in JOINT_NAMES], dtype=np.float64)
