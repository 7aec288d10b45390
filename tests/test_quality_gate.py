"""Quality gate on the bundled models: each bundled ONNX graph is the export of the committed
checkpoint, and agrees with it in torch on a held-out pose. (That each meshes the viewer's T-pose
as one main component, ≥ 99 % of the area: tests/test_bundled_models.py.)"""

from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
import torch

from ngif_export.metadata import file_sha256
from ngif_serve.contract import CHECKPOINT_KEY
from ngif_serve.model_file import read_model
from ngif_serve.settings import default_model_path
from ngif_train.body.mannequin import load_mannequin
from ngif_train.model.checkpoint import load_checkpoint
from ngif_train.synth.motions import TEST_MOTIONS, motion_frames

REPO = Path(__file__).resolve().parents[1]
BUNDLED = {  # garment → (checkpoint, its bundled export)
    "dress": (REPO / "models" / "default" / "model.pt", default_model_path()),
    "tight": (REPO / "models" / "tight" / "model.pt", default_model_path().with_name("tight.onnx")),
}
SDF_TOLERANCE = 1e-4  # metres, the exporter's parity bound


def _held_out_points(betas: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A mid-sequence pose of the first held-out motion, and 400 points: 300 near its posed body
    (skin vertices moved by 2 cm noise) and 100 anywhere in the joints' box grown by 30 cm."""
    body = load_mannequin(betas)
    poses, _ = motion_frames(TEST_MOTIONS[0], body.skeleton, n_frames=8)
    pose = poses[4]
    vertices, joints = body.pose(pose, np.zeros(3))
    rng = np.random.default_rng(seed)
    skin = vertices[0][rng.choice(vertices.shape[1], 300, replace=False)] + rng.normal(0, 0.02, (300, 3))
    box = rng.uniform(joints[0].min(0) - 0.3, joints[0].max(0) + 0.3, (100, 3))
    return pose, np.vstack([skin, box]).astype(np.float32)


@pytest.mark.parametrize("garment", sorted(BUNDLED))
def test_bundled_graph_is_the_checkpoints_export(garment: str) -> None:
    checkpoint_path, onnx_path = BUNDLED[garment]
    _, info = read_model(onnx_path)
    assert info.metadata[CHECKPOINT_KEY] == file_sha256(checkpoint_path), (
        f"{onnx_path.name} was exported from another checkpoint than {checkpoint_path}: re-export it"
    )
    checkpoint = load_checkpoint(checkpoint_path)
    betas = np.asarray(checkpoint.info.betas, dtype=np.float32)
    pose, points = _held_out_points(betas)
    feeds = {
        "points": points,
        "pose": pose.astype(np.float32),
        "betas": betas,
        "transl": np.zeros(3, np.float32),
    }
    session = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    served = session.run(["sdf"], feeds)[0]
    with torch.no_grad():
        truth = checkpoint.model.float().eval().sdf(*(torch.from_numpy(v) for v in feeds.values())).numpy()
    assert (np.abs(truth) < 0.05).mean() > 0.5  # most points near the surface, where it matters
    error = np.abs(served - truth).max()
    assert error <= SDF_TOLERANCE, f"{garment}: max |Δsdf| {error:.2e} m over {len(points)} points"
