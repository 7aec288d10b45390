"""The synthetic subject: motion library, determinism, watertight scans, the dress is not LBS."""

import igl
import numpy as np
import pytest
import trimesh
from viewer_presets import viewer_presets

from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.parts import body_parts
from ngif_train.body.skinning import skin_points
from ngif_train.body.smpl_tree import JOINT_NAMES
from ngif_train.synth.garment import DressStyle, dress_mesh
from ngif_train.synth.joint_limits import JOINT_LIMITS
from ngif_train.synth.motions import (
    FAMILIES,
    INTERPENETRATING,
    MOTIONS,
    OOD_MOTIONS,
    PRESET_NAMES,
    TEST_MOTIONS,
    TRAIN_MOTIONS,
    TWIST_REACH,
    motion_frames,
    motion_poses,
    preset_pose,
)
from ngif_train.synth.penetration import REST_OVERLAP, penetration
from ngif_train.synth.subject import scan_frame


@pytest.fixture(scope="module")
def body():
    return load_mannequin()


def _within_limits(poses: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
    """Per frame, whether every component of poses (N, 72) lies in JOINT_LIMITS."""
    p = poses.reshape(-1, 24, 3)
    return np.all(
        (p >= JOINT_LIMITS[..., 0] - tolerance) & (p <= JOINT_LIMITS[..., 1] + tolerance), axis=(1, 2)
    )


def test_motion_library_is_plausible(body) -> None:
    assert len(TRAIN_MOTIONS) >= 40 and sum(MOTIONS[m].frames for m in TRAIN_MOTIONS) >= 1000
    assert len(TEST_MOTIONS) >= 8 and OOD_MOTIONS == ("run", "kick")
    for name in MOTIONS:
        poses, trans = motion_frames(name, body.skeleton, n_frames=96)
        assert _within_limits(poses).all(), name
        step = np.abs(np.diff(poses, axis=0)).max()
        assert step < 0.4, f"{name} jumps by {step:.2f} rad between frames"
        assert np.isfinite(trans).all()
        assert np.ptp(poses, axis=0).max() > 0.05, f"{name} barely moves"


def test_library_covers_the_families_and_holds_out_whole_sequences(body) -> None:
    families = {MOTIONS[m].family for m in TRAIN_MOTIONS}
    for family in ("walk", "run", "leg_raise", "squat", "lunge", "sit", "torso", "arm_raise", "wave", "turn"):
        assert family in families
    assert any("+" in f for f in families), "no combined arm and leg motions"
    assert len({*TRAIN_MOTIONS, *TEST_MOTIONS, *OOD_MOTIONS}) == len(MOTIONS)
    for name in TEST_MOTIONS:
        assert MOTIONS[name].family in FAMILIES
    train = np.concatenate([motion_poses(m) for m in TRAIN_MOTIONS])
    for name in TEST_MOTIONS + OOD_MOTIONS:
        spec = MOTIONS[name]
        assert all(MOTIONS[m].params != spec.params for m in TRAIN_MOTIONS), f"{name} is a training sequence"
        gap = np.abs(motion_poses(name)[:, None] - train[None]).max(-1).min()
        assert gap > 1e-3, f"{name} repeats a training frame"


def test_training_turns_every_limb_about_its_length() -> None:
    """Upper arms, forearms, hands and thighs twist both ways in training (the families alone
    never do, and an unseen twist broke the dress), and some held-out sequences twist too."""
    train = np.concatenate([motion_poses(m) for m in TRAIN_MOTIONS]).reshape(-1, 24, 3)
    for (joint, axis), reach in TWIST_REACH.items():
        values = train[:, JOINT_NAMES.index(joint), axis]
        assert values.min() < -reach / 2 and values.max() > reach / 2, (joint, axis)
    twisted = [m for m in TEST_MOTIONS if MOTIONS[m].twists]
    assert len(twisted) >= 3 and all(m not in TRAIN_MOTIONS for m in twisted)


def test_viewer_presets_are_in_the_training_distribution() -> None:
    presets = viewer_presets()
    assert set(presets) == set(PRESET_NAMES)
    for name, pose in presets.items():
        np.testing.assert_allclose(preset_pose(name), pose, atol=1e-9)
    train = np.concatenate([motion_poses(m) for m in TRAIN_MOTIONS])
    for name, pose in presets.items():
        gap = np.abs(train - pose).max(-1).min()
        assert gap < 0.15, f"viewer preset {name}: nearest training frame differs by {gap:.2f} rad"


def test_no_viewer_preset_pushes_a_part_into_another(body) -> None:
    for name in PRESET_NAMES:
        depth, _ = penetration(body, preset_pose(name))
        assert depth < REST_OVERLAP + 0.005, f"{name}: a part {depth * 1000:.0f} mm inside another"


@pytest.mark.slow
def test_the_interpenetrating_training_motions_are_named(body) -> None:
    assert set(INTERPENETRATING) <= set(TRAIN_MOTIONS)
    for name in INTERPENETRATING:
        deepest = max(penetration(body, pose)[0] for pose in motion_poses(name)[::2])
        assert deepest > REST_OVERLAP + 0.015, name
    # the Wave preset's own hold keeps the raised hand clear of the head
    assert (
        max(penetration(body, pose)[0] for pose in motion_poses("hold_wave_clear")[::2])
        < REST_OVERLAP + 0.005
    )


def _frames(body, motions, per_motion):
    for name in motions:
        poses, trans = motion_frames(name, body.skeleton, n_frames=per_motion)
        yield from ((name, poses[k], trans[k]) for k in range(per_motion))


@pytest.mark.slow
def test_scans_are_watertight_for_every_family(body) -> None:
    parts = body_parts(body.faces)
    one_per_family = {MOTIONS[m].family: m for m in TRAIN_MOTIONS + OOD_MOTIONS}
    for garment in ("dress", "tight", "none"):
        for name, pose, transl in _frames(body, one_per_family.values(), 1 if garment == "none" else 2):
            scan = scan_frame(body, parts, pose, transl, garment, seed=0)
            assert scan.is_watertight and scan.is_winding_consistent, (garment, name)
            assert scan.volume > 0.05, (garment, name)


def test_subject_is_deterministic(body) -> None:
    parts = body_parts(body.faces)
    poses, trans = motion_frames("walk_00", body.skeleton, n_frames=8)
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
    for _name, pose, transl in _frames(body, OOD_MOTIONS, 6):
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
