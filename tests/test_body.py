"""Body kinematics: rotations, FK against mannequin-x, folded weights, the SMPL-file loader."""

import pickle
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse
import torch
from scipy.spatial.transform import Rotation

from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.rotations import axis_angle_to_matrix
from ngif_train.body.skeleton import Skeleton
from ngif_train.body.smpl_file import load_smpl
from ngif_train.body.smpl_tree import PARENTS
from ngif_train.errors import DataError


def test_rodrigues_matches_scipy_and_is_exact_at_zero() -> None:
    rng = np.random.default_rng(0)
    aa = np.concatenate([rng.normal(0, 1.5, (200, 3)), rng.normal(0, 1e-6, (20, 3)), np.zeros((1, 3))])
    ours = axis_angle_to_matrix(torch.as_tensor(aa)).numpy()
    assert np.abs(ours - Rotation.from_rotvec(aa).as_matrix()).max() < 1e-12
    assert np.array_equal(ours[-1], np.eye(3))
    x = torch.zeros(1, 3, dtype=torch.float64, requires_grad=True)
    axis_angle_to_matrix(x).sum().backward()
    assert torch.isfinite(x.grad).all()


def _mannequin_pose(pose: np.ndarray, transl: np.ndarray) -> dict[str, np.ndarray]:
    """mannequin-x parameters for one SMPL pose (72,) and translation (3,).

    SMPL's root orientation turns about the root joint, which is mannequin-x's `pelvis_rotation`
    (its `global_rotation` turns about the origin). mannequin-x has no rotation for SMPL joints
    22/23 (the hands): those entries must be zero for the two to agree.
    """
    return {
        "body_pose": np.asarray(pose[3:66], dtype=np.float64).reshape(21, 3),
        "hand_pose": np.zeros((30, 3)),
        "head_pose": np.zeros((3, 3)),
        "pelvis_rotation": np.asarray(pose[:3], dtype=np.float64),
        "global_rotation": np.zeros(3),
        "global_translation": np.asarray(transl, dtype=np.float64),
    }


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fk_and_skinning_reproduce_mannequin_x(seed: int) -> None:
    from mannequin import Mannequin

    rng = np.random.default_rng(seed)
    betas = np.zeros(10) if seed == 0 else rng.normal(0, 1.0, 10)
    body = load_mannequin(betas)
    figure = Mannequin("wooden", shape=betas.astype(np.float32))
    for _ in range(3):
        pose = rng.normal(0, 0.5, 72)
        pose[66:] = 0.0  # mannequin-x has no rotation for SMPL's hand joints
        transl = rng.normal(0, 0.5, 3)
        vertices, joints = body.pose(pose, transl)
        params = _mannequin_pose(pose, transl) | {"shape": betas.astype(np.float32)}
        assert np.abs(vertices[0] - figure.vertices(params)).max() <= 1e-5
        assert np.abs(joints[0] - figure.joint_transforms(params)[:24, :3, 3]).max() <= 1e-5


def test_rest_pose_transforms_are_pure_translation() -> None:
    body = load_mannequin()
    fk = Skeleton(body.skeleton, torch.float64)
    transl = torch.tensor([[0.1, -0.2, 0.3]], dtype=torch.float64)
    joints, transforms = fk(
        torch.zeros(1, 72, dtype=torch.float64), torch.zeros(1, 10, dtype=torch.float64), transl
    )
    assert torch.allclose(transforms[0, :, :3, :3], torch.eye(3, dtype=torch.float64).expand(24, 3, 3))
    assert torch.allclose(transforms[0, :, :3, 3], transl.expand(24, 3))
    assert torch.allclose(joints[0], torch.as_tensor(body.rest_joints()) + transl)


def test_folded_weights_are_a_partition_of_unity() -> None:
    w = load_mannequin().weights
    assert w.shape[1] == 24 and (w >= 0).all()
    assert np.allclose(w.sum(1), 1.0)
    assert w[:, 22].max() > 0.99 and w[:, 23].max() > 0.99  # fingers folded onto the hand joints


def _fake_smpl(n_verts: int = 60, seed: int = 0) -> dict[str, np.ndarray]:
    """Random arrays with the structure of an SMPL model file (not a body, just the layout)."""
    rng = np.random.default_rng(seed)
    weights = rng.random((n_verts, 24)) ** 4
    regressor = rng.random((24, n_verts))
    return {
        "v_template": rng.normal(0, 0.3, (n_verts, 3)),
        "shapedirs": rng.normal(0, 0.01, (n_verts, 3, 10)),
        "posedirs": rng.normal(0, 0.01, (n_verts, 3, 207)),
        "J_regressor": regressor / regressor.sum(1, keepdims=True),
        "weights": weights / weights.sum(1, keepdims=True),
        "kintree_table": np.array([[2**32 - 1, *PARENTS[1:]], list(range(24))], dtype=np.int64),
        "f": rng.integers(0, n_verts, (40, 3)),
    }


def _reference_smpl(
    a: dict[str, np.ndarray], betas: np.ndarray, pose: np.ndarray, transl: np.ndarray
) -> np.ndarray:
    """Textbook SMPL (Loper et al. 2015), written independently of ngif's code, with scipy rotations."""
    v_shaped = a["v_template"] + a["shapedirs"] @ betas
    joints = a["J_regressor"] @ v_shaped
    rots = Rotation.from_rotvec(pose.reshape(24, 3)).as_matrix()
    v_posed = v_shaped + a["posedirs"] @ (rots[1:] - np.eye(3)).reshape(-1)
    world = [None] * 24
    for j in range(24):
        local = np.eye(4)
        local[:3, :3] = rots[j]
        local[:3, 3] = joints[j] - (joints[PARENTS[j]] if j else 0)
        world[j] = local if j == 0 else world[PARENTS[j]] @ local
    rel = np.stack(
        [w @ np.block([[np.eye(3), -joints[j][:, None]], [np.zeros((1, 3)), 1]]) for j, w in enumerate(world)]
    )
    blended = np.einsum("vj,jab->vab", a["weights"], rel)
    return np.einsum("vab,vb->va", blended[:, :3, :3], v_posed) + blended[:, :3, 3] + transl


def test_smpl_npz_loader_matches_reference_smpl(tmp_path: Path) -> None:
    a = _fake_smpl()
    path = tmp_path / "SMPL_FAKE.npz"
    np.savez(path, **a)
    rng = np.random.default_rng(3)
    betas, pose, transl = rng.normal(0, 1, 10), rng.normal(0, 0.4, 72), rng.normal(0, 0.3, 3)
    body = load_smpl(path, betas)
    vertices, _ = body.pose(pose, transl)
    assert np.abs(vertices[0] - _reference_smpl(a, betas, pose, transl)).max() < 1e-10
    assert body.pose_dirs is not None and body.name == "smpl:SMPL_FAKE.npz"


def test_smpl_pkl_loader_reads_chumpy_pickles_without_chumpy(tmp_path: Path, monkeypatch) -> None:
    a = _fake_smpl()

    class Ch:  # pickled as chumpy.ch.Ch, like the official files; chumpy is not installed
        def __init__(self, x: np.ndarray) -> None:
            self.x = x

        def __reduce__(self):
            return (object.__new__, (type(self),), {"x": self.x})

    module = types.ModuleType("chumpy.ch")
    Ch.__module__, Ch.__qualname__ = "chumpy.ch", "Ch"
    module.Ch = Ch
    monkeypatch.setitem(sys.modules, "chumpy", types.ModuleType("chumpy"))
    monkeypatch.setitem(sys.modules, "chumpy.ch", module)
    raw = dict(a, shapedirs=Ch(a["shapedirs"]), J_regressor=scipy.sparse.csc_matrix(a["J_regressor"]))
    path = tmp_path / "basicModel_neutral.pkl"
    path.write_bytes(pickle.dumps(raw, protocol=2))
    monkeypatch.delitem(sys.modules, "chumpy")
    monkeypatch.delitem(sys.modules, "chumpy.ch")
    body = load_smpl(path)
    assert np.allclose(body.vertices, a["v_template"])
    assert np.allclose(body.skeleton.rest_joints, a["J_regressor"] @ a["v_template"])


@pytest.mark.parametrize("content", [b"not a model", None])
def test_smpl_loader_rejects_bad_files(tmp_path: Path, content: bytes | None) -> None:
    path = tmp_path / "SMPL_BAD.npz"
    if content is None:
        np.savez(path, v_template=np.zeros((3, 3)))
    else:
        path.write_bytes(content)
    with pytest.raises(DataError, match=r"SMPL_BAD\.npz"):
        load_smpl(path)
