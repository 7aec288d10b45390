"""A z-up motion (AMASS) turned into the model's y-up world (docs/conventions.md).

The whole world turns by ``Z_UP_TO_Y_UP`` (about x, −90°: +z → +y, +y → −z). SMPL turns the
root about the rest pelvis J0 (which depends on the betas) and then adds ``trans``, so a posed
point is R_root (x − J0) + J0 + t; turned, it is (R R_root)(x − J0) + J0 + t' with
t' = R (J0 + t) − J0. Only the root orientation and the translation change.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ngif_serve.engine.motion import Motion
from ngif_serve.engine.rotation import axis_angles, matrices
from ngif_serve.engine.runtime import Body, ModelRuntime

Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def turned_upright(motion: Motion, pelvis: np.ndarray) -> Motion:
    """``motion`` (z-up) in y-up coordinates; ``pelvis``: its body's rest root joint J0 [3]."""
    poses = motion.poses.astype(np.float64)
    poses[:, :3] = axis_angles(Z_UP_TO_Y_UP @ matrices(poses[:, :3]))
    trans = (pelvis + motion.trans) @ Z_UP_TO_Y_UP.T - pelvis
    return replace(motion, poses=poses.astype(np.float32), trans=trans.astype(np.float32), up="y")


def rest_pelvis(runtime: ModelRuntime, betas: np.ndarray) -> np.ndarray:
    """J0 of the body ``betas``: the model's root joint in the zero pose without translation."""
    return runtime.joints(Body(np.zeros(72, np.float32), betas, np.zeros(3, np.float32)))[0]


def in_model_frame(motion: Motion, runtime: ModelRuntime) -> Motion:
    """``motion`` in the model's y-up world: as it is when y-up, else turned about its rest pelvis."""
    if motion.up == "y":
        return motion
    betas = motion.body(0, runtime.info.default_betas).betas
    return turned_upright(motion, rest_pelvis(runtime, betas).astype(np.float64))
