"""z-up motions (AMASS) turned into the model's y-up world: the numpy axis-angle round trip (near 0
and π too), the root of an identity frame, and the fake model's posed joints of the motion made
y-up, which are the z-up motion's turned (for a body whose rest pelvis is not the default's too)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from motions import arm_raise

from ngif_serve.engine.motion import Motion
from ngif_serve.engine.rotation import axis_angles, matrices
from ngif_serve.engine.runtime import ModelRuntime, load_runtime
from ngif_serve.engine.up_axis import Z_UP_TO_Y_UP, in_model_frame, turned_upright

BETAS = [1.5, -1.0, 0, 0, 0, 0, 0, 0, 0, 0]  # a taller body: its rest pelvis is not the default's


@pytest.fixture(scope="module")
def runtime(fake_model: Path) -> ModelRuntime:
    return load_runtime(fake_model, 1, 4096)


def test_axis_angle_round_trip_near_zero_and_pi() -> None:
    rng = np.random.default_rng(0)
    axes = rng.normal(size=(8, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.array([0.0, 1e-9, 1e-4, 0.5, 2.0, np.pi - 1e-4, np.pi - 1e-9, np.pi])
    vectors = np.concatenate([axes * a for a in angles] + [np.eye(3) * np.pi, -np.eye(3) * np.pi])
    rotations = matrices(vectors)
    np.testing.assert_allclose(
        rotations @ rotations.transpose(0, 2, 1), np.broadcast_to(np.eye(3), rotations.shape), atol=1e-12
    )
    back = axis_angles(rotations)
    np.testing.assert_allclose(matrices(back), rotations, atol=1e-12)
    below_pi = np.linalg.norm(vectors, axis=1) < np.pi - 1e-6
    np.testing.assert_allclose(back[below_pi], vectors[below_pi], atol=1e-9)
    at_pi = ~below_pi  # ±axis: the same rotation; the angle stays π
    np.testing.assert_allclose(
        np.linalg.norm(back[at_pi], axis=1), np.linalg.norm(vectors[at_pi], axis=1), atol=1e-6
    )
    np.testing.assert_allclose(
        matrices([[0, 0, np.pi / 2]])[0], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15
    )


def test_an_identity_root_becomes_the_world_turn() -> None:
    motion = Motion.checked(np.zeros((1, 72)), [[0.2, -0.1, 0.9]], None, 30, "z")
    pelvis = np.array([0.0, 0.93, 0.0])
    turned = turned_upright(motion, pelvis)
    assert turned.up == "y"
    np.testing.assert_allclose(matrices(turned.poses[:, :3])[0], Z_UP_TO_Y_UP, atol=1e-6)
    np.testing.assert_allclose(turned.poses[0, :3], [-np.pi / 2, 0, 0], atol=1e-6)
    # R (J0 + t) - J0: (0.2, 0.83, 0.9) → (0.2, 0.9, -0.83), less J0
    np.testing.assert_allclose(turned.trans[0], [0.2, 0.9 - 0.93, -0.83], atol=1e-6)
    np.testing.assert_array_equal(turned.poses[:, 3:], motion.poses[:, 3:])


def posed_joints(runtime: ModelRuntime, motion: Motion) -> np.ndarray:
    return np.stack([runtime.joints(motion.body(i, runtime.info.default_betas)) for i in range(len(motion))])


@pytest.mark.parametrize("betas", [None, BETAS])
def test_z_up_joints_turned_equal_the_y_up_motions(runtime: ModelRuntime, betas: list[float] | None) -> None:
    """AMASS-style: standing z-up is a root of +90° about x. The same motion made y-up (a root
    turned by −90° about x, a translation about the rest pelvis) has the z-up joints turned."""
    frames = 4
    poses = arm_raise(frames)
    poses[:, :3] = [[np.pi / 2, 0, 0], [np.pi / 2, 0.3, 0], [1.2, 0.4, -0.5], [np.pi / 2, 0, np.pi - 0.01]]
    trans = np.stack([np.linspace(0, 0.5, frames), np.linspace(0, -0.3, frames), np.full(frames, 0.95)], 1)
    z_up = Motion.checked(poses, trans, betas, 30, "z")
    y_up = in_model_frame(z_up, runtime)
    assert y_up.up == "y" and in_model_frame(y_up, runtime) is y_up
    expected = posed_joints(runtime, z_up) @ Z_UP_TO_Y_UP.T
    np.testing.assert_allclose(posed_joints(runtime, y_up), expected, atol=2e-5)
    standing = posed_joints(runtime, y_up)[0]
    assert standing[15, 1] - standing[0, 1] > 0.4  # the head above the pelvis, along +y
    np.testing.assert_allclose(y_up.poses[0, :3], 0, atol=1e-6)
