"""The synthetic subject: motion library, determinism, watertight scans, the dress is not LBS."""

import igl
import numpy as np
import pytest
import trimesh

from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.skinning import skin_points
from ngif_train.synth.garment import DressStyle, dress_mesh
from ngif_train.synth.joint_limits import within_limits
from ngif_train.synth.motions import MOTIONS, TEST_MOTIONS, TRAIN_MOTIONS, motion_frames
from ngif_train.synth.scan import body_parts
from ngif_train.synth.subject import scan_frame


@pytest.fixture(scope="module")
def body():
    return load_mannequin()


def test_motion_library_is_plausible(body) -> None:
    assert len(MOTIONS) >= 8
    assert set(TRAIN_MOTIONS).isdisjoint(TEST_MOTIONS) and len(TEST_MOTIONS) == 2
    for name in MOTIONS:
        poses, trans = motion_frames(name, 48, body.skeleton)
        assert within_limits(poses).all(), name
        step = np.abs(np.diff(np.vstack([poses, poses[:1]]), axis=0)).max()
        assert step < 0.4, f"{name} jumps by {step:.2f} rad between frames"
        assert np.isfinite(trans).all()
        assert np.ptp(poses, axis=0).max() > 0.2, f"{name} barely moves"


def _frames(body, motions, per_motion):
    for name in motions:
        poses, trans = motion_frames(name, per_motion, body.skeleton)
        yield from ((name, poses[k], trans[k]) for k in range(per_motion))


def test_scans_are_watertight_for_every_motion(body) -> None:
    parts = body_parts(body.faces)
    for garment in ("dress", "none"):
        for name, pose, transl in _frames(body, MOTIONS, 1 if garment == "none" else 2):
            scan = scan_frame(body, parts, pose, transl, garment, seed=0)
            assert scan.is_watertight and scan.is_winding_consistent, (garment, name)
            assert scan.volume > 0.05, (garment, name)


def test_subject_is_deterministic(body) -> None:
    parts = body_parts(body.faces)
    poses, trans = motion_frames("walk", 8, body.skeleton)
    a = scan_frame(body, parts, poses[3], trans[3], "dress", seed=7)
    b = scan_frame(body, parts, poses[3], trans[3], "dress", seed=7)
    c = scan_frame(body, parts, poses[3], trans[3], "dress", seed=8)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert not (len(a.vertices) == len(c.vertices) and np.array_equal(a.vertices, c.vertices))


def test_dress_is_not_skinned_rest_dress(body) -> None:
    """LBS of the rest-pose dress with nearest-body weights misses the true dress by ≥ 1 cm (mean)."""
    rest_joints = body.rest_joints()
    rest = dress_mesh(body.vertices, body.weights, rest_joints, np.zeros(72), DressStyle())
    _, nearest = trimesh.proximity.ProximityQuery(
        trimesh.Trimesh(body.vertices, body.faces, process=False)
    ).vertex(rest.vertices)
    weights = body.weights[nearest]
    import torch

    from ngif_train.body.skeleton import Skeleton

    fk = Skeleton(body.skeleton, torch.float64)
    gaps = []
    for _name, pose, transl in _frames(body, TEST_MOTIONS, 6):
        vertices, joints = body.pose(pose, transl)
        true = dress_mesh(vertices[0], body.weights, joints[0], pose, DressStyle())
        _, transforms = fk(
            torch.as_tensor(pose[None]),
            torch.zeros(1, 10, dtype=torch.float64),
            torch.as_tensor(transl[None]),
        )
        skinned = skin_points(
            torch.as_tensor(rest.vertices[None]), torch.as_tensor(weights[None]), transforms
        )[0]
        d2, _, _ = igl.point_mesh_squared_distance(
            skinned.numpy(), true.vertices, true.faces.astype(np.int64)
        )
        gaps.append(np.sqrt(d2).mean())
    assert np.mean(gaps) >= 0.01, f"mean LBS gap {np.mean(gaps) * 1000:.1f} mm"
