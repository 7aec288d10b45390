"""The fake model honours the ONNX contract the exporter produces."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
from fake_model import REST

from ngif_serve.api.settings import default_model_path
from ngif_serve.engine.contract import OUTPUTS
from ngif_serve.engine.model_file import read_model


@pytest.fixture(scope="module")
def session(fake_model: Path) -> ort.InferenceSession:
    return ort.InferenceSession(str(fake_model), providers=["CPUExecutionProvider"])


def run(
    session: ort.InferenceSession, points: np.ndarray, pose=None, transl=(0, 0, 0)
) -> dict[str, np.ndarray]:
    feed = {
        "points": np.asarray(points, np.float32),
        "pose": np.zeros(72, np.float32) if pose is None else np.asarray(pose, np.float32),
        "betas": np.zeros(10, np.float32),
        "transl": np.asarray(transl, np.float32),
    }
    return dict(zip(OUTPUTS, session.run(list(OUTPUTS), feed), strict=True))


def test_contract_and_metadata(fake_model: Path) -> None:
    _, info = read_model(fake_model)  # raises on any contract break
    meta = info.metadata
    assert info.bounds_margin > 0
    json.loads(json.dumps(meta))  # all JSON-serialisable


def test_metadata_is_a_real_exports(fake_model: Path) -> None:
    """The same keys as the bundled model's (made by ngif-export), and the same fixed values."""
    fake, real = read_model(fake_model)[1].metadata, read_model(default_model_path())[1].metadata
    assert fake.keys() == real.keys()
    for key in ("ngif.format", "ngif.conventions", "ngif.joint_names", "ngif.outputs"):
        assert fake[key] == real[key], key


def test_sdf_sign_normals_unit(session: ort.InferenceSession) -> None:
    rng = np.random.default_rng(0)
    pts = rng.uniform([-1, -0.2, -0.5], [1, 2, 0.5], (2000, 3))
    out = run(session, np.vstack([[[0, 1.0, 0], [0, 1.0, 3.0]], pts]))
    assert out["sdf"][0] < 0 < out["sdf"][1]  # inside the torso, far in front
    np.testing.assert_allclose(np.linalg.norm(out["normals"], axis=1), 1, atol=1e-5)
    eps = 1e-3  # normals are the SDF gradient direction
    grad = np.stack(
        [
            (run(session, pts + eps * e)["sdf"] - run(session, pts - eps * e)["sdf"]) / (2 * eps)
            for e in np.eye(3)
        ],
        axis=1,
    )
    cos = (grad / np.linalg.norm(grad, axis=1, keepdims=True) * out["normals"][2:]).sum(axis=1)
    assert np.percentile(cos, 1) > 0.999


def test_joints_are_the_real_skeletons_forward_kinematics(session: ort.InferenceSession) -> None:
    """The fake's in-graph FK equals ``ngif_train``'s Skeleton on the fake's rest joints (its height
    shape ``betas[0]`` as a joint direction), for random poses, shapes and translations."""
    import torch

    from ngif_train.body.skeleton import Skeleton, SkeletonData

    rest = np.asarray(REST)
    dirs = np.zeros((*rest.shape, 10))
    dirs[..., 0] = 0.05 * rest
    skeleton = Skeleton(SkeletonData(rest, dirs), dtype=torch.float64)
    rng = np.random.default_rng(0)
    for _ in range(5):
        pose, betas, transl = rng.uniform(-1, 1, 72), rng.normal(0, 1, 10), rng.normal(0, 0.5, 3)
        feed = {"points": np.zeros((1, 3)), "pose": pose, "betas": betas, "transl": transl}
        fake = session.run(["joints"], {k: np.asarray(v, np.float32) for k, v in feed.items()})[0]
        with torch.no_grad():
            real = skeleton(*(torch.as_tensor(v)[None] for v in (pose, betas, transl)))[0][0].numpy()
        np.testing.assert_allclose(fake, real, atol=2e-5)


def test_far_outside_training_has_no_surface(session: ort.InferenceSession) -> None:
    pose = np.zeros(72)
    pose[5] = 3.5
    assert run(session, [[0, 1.0, 0]], pose=pose)["sdf"][0] > 1.0
