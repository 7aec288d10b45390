"""Quality gate on the bundled models: each bundled ONNX graph is the export of the committed
checkpoint, agrees with it in torch on a held-out pose, and still meshes held-out frames as well
as docs/evaluation.md says (within a stated margin). (That each meshes the viewer's presets whole:
tests/test_bundled_models.py.)"""

import math

import numpy as np
import onnxruntime as ort
import pytest
import torch
import trimesh
from bundled import CHECKPOINTS, COATS, EXPORTS

from ngif_export.metadata import file_sha256
from ngif_serve.engine.contract import CHECKPOINT_KEY
from ngif_serve.engine.integrity import SDF_TOLERANCE
from ngif_serve.engine.model_file import read_model
from ngif_serve.engine.pipeline import Meshing
from ngif_serve.engine.runtime import Body, ModelRuntime
from ngif_serve.engine.timing import Deadline, StageTimer
from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.parts import body_parts
from ngif_train.evaluation.metrics import evaluate_meshes
from ngif_train.model.checkpoint import load_checkpoint
from ngif_train.synth.motions import TEST_MOTIONS, motion_frames
from ngif_train.synth.subject import scan_frame

BUNDLED = {garment: (CHECKPOINTS[garment], EXPORTS[garment]) for garment in EXPORTS}  # garment → both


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


# (garment, held-out frame) → (P2S mm, IoU, ghost area %) of the bundled model, measured by the
# test below at 256³ (the held-out figures of docs/evaluation.md use more samples: within a few %).
# test_walk_twist_004 turns the limbs about their length (docs/data.md); the dress model trained on
# one twisted draw per family grew a fan of debris beside its hand there (ghost 8.7 %), the bundled
# one (three draws) does not (docs/evaluation.md).
HELD_OUT = {
    ("dress", "test_walk", 0): (1.28, 0.977, 0.28),
    ("dress", "test_arm_raise", 0): (1.47, 0.975, 0.44),
    ("dress", "test_lunge", 0): (3.12, 0.945, 1.40),
    ("dress", "test_walk_twist", 4): (1.90, 0.963, 0.65),
    ("tight", "test_walk", 0): (0.60, 0.989, 0.00),
    ("tight", "test_arm_raise", 0): (0.89, 0.984, 0.28),
    ("tight", "test_lunge", 0): (0.66, 0.983, 0.00),
    ("tight", "test_walk_twist", 4): (0.76, 0.985, 0.25),
    ("none", "test_walk", 0): (1.24, 0.982, 0.25),  # the multi-shape model at its mean (training) shape
    ("none", "test_arm_raise", 0): (1.48, 0.976, 0.68),
    ("none", "test_lunge", 0): (1.06, 0.984, 0.02),
}
P2S_MARGIN = 1.25  # a retrained or re-exported model may be this much worse before the gate fails
IOU_MARGIN = 0.015
GHOST_MARGIN = 0.5  # percentage points


@pytest.mark.slow
@pytest.mark.parametrize(("garment", "motion", "frame"), sorted(HELD_OUT))
def test_bundled_model_holds_its_held_out_figures(garment: str, motion: str, frame: int) -> None:
    _, onnx_path = BUNDLED[garment]
    model, info = read_model(onnx_path)
    runtime = ModelRuntime(model, info, threads=2, chunk_points=16384)
    body = load_mannequin(np.asarray(info.default_betas, dtype=np.float64))
    poses, trans = motion_frames(motion, body.skeleton)
    served = Body.of(poses[frame].tolist(), list(info.default_betas), trans[frame].tolist())
    mesh = Meshing(256).surface(runtime, served, "mesh", Deadline(math.inf), StageTimer())[0].mesh
    truth = scan_frame(
        body, body_parts(body.faces), poses[frame], trans[frame], garment, seed=0, coat=COATS[garment]
    )
    metrics = evaluate_meshes(
        trimesh.Trimesh(mesh.vertices, mesh.faces, process=False), truth, n_surface=50_000, n_volume=100_000
    )
    p2s, iou, ghost = HELD_OUT[garment, motion, frame]
    print(
        f"{garment} {motion}_{frame:03d}: P2S {metrics.p2s_mm:.2f} mm, IoU {metrics.iou:.3f}, "
        f"ghost {metrics.ghost_pct:.2f} %"
    )
    assert metrics.p2s_mm <= P2S_MARGIN * p2s, f"P2S {metrics.p2s_mm:.2f} mm, recorded {p2s}"
    assert metrics.iou >= iou - IOU_MARGIN, f"IoU {metrics.iou:.3f}, recorded {iou}"
    assert metrics.ghost_pct <= ghost + GHOST_MARGIN, f"ghost {metrics.ghost_pct:.2f} %, recorded {ghost}"
