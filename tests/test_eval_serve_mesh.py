"""`ngif-eval` meshes with the server's own mesher: the same mesh for a pose from the torch model
(`reconstruct`) and from its exported ONNX graph (`ngif_serve.engine.pipeline.animate`), and the shared
`extract` on an exact SDF. The model is untrained (random weights, its SDF shifted to cross the box)."""

import io
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial import cKDTree
from smoke_run import smoke_config

from ngif_export.onnx_export import export_graph
from ngif_serve.engine.extraction import BAND_LIPSCHITZ, FINE_BAND_LIPSCHITZ
from ngif_serve.engine.grid import plan_grid
from ngif_serve.engine.model_file import read_model
from ngif_serve.engine.pipeline import animate, extract
from ngif_serve.engine.runtime import Body, ModelRuntime
from ngif_serve.engine.timing import Deadline, StageTimer
from ngif_train.body.mannequin import load_mannequin
from ngif_train.evaluation.metrics import evaluate_meshes
from ngif_train.evaluation.reconstruct import posed_joints, reconstruct, sdf_function
from ngif_train.model.checkpoint import CheckpointInfo, load_checkpoint, save_checkpoint
from ngif_train.model.config import to_dict
from ngif_train.model.neural_gif import NeuralGIF

pytestmark = pytest.mark.slow  # exports a model and meshes it twice

POSE = np.zeros(72)
POSE[[5, 8, 50]] = 0.4, -0.4, 0.6  # hips apart, left shoulder raised
BETAS = np.array([0.5, -0.3, 0, 0, 0, 0, 0, 0, 0, 0], dtype=np.float64)
TRANSL = np.array([0.1, 0.0, -0.2])
INFO = CheckpointInfo(betas=(0.0,) * 10, bounds_margin=0.3)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """An untrained smoke-sized model (checkpoint, ONNX): a fifth of its posed box lies inside."""
    torch.manual_seed(0)
    config = smoke_config()
    model = NeuralGIF(config.model, load_mannequin().skeleton)
    low, high = INFO.posed_box(posed_joints(model, POSE, BETAS, TRANSL))
    points = np.random.default_rng(0).uniform(low, high, (20_000, 3)).astype(np.float32)
    inside = np.quantile(sdf_function(model, POSE, BETAS, TRANSL)(points), 0.2)
    with torch.no_grad():
        model.sdf_net.mlp.out.bias -= float(inside)
    root = tmp_path_factory.mktemp("tiny_model")
    ckpt, onnx_path = root / "model.pt", root / "model.onnx"
    save_checkpoint(ckpt, model, to_dict(config), INFO)
    export_graph(load_checkpoint(ckpt), ckpt, onnx_path)
    return ckpt, onnx_path


def _nearest(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each point of `a` to its nearest point of `b`, and that point's index."""
    return cKDTree(b).query(a)


def test_eval_mesh_is_the_servers_mesh(tiny: tuple[Path, Path]) -> None:
    ckpt, onnx_path = tiny
    model, info = read_model(onnx_path)
    runtime = ModelRuntime(model, info, threads=2, chunk_points=65_536)
    body = Body.of(POSE.tolist(), BETAS.tolist(), TRANSL.tolist())
    served = animate(
        runtime, body, 64, "network", Deadline(600), StageTimer(), BAND_LIPSCHITZ, FINE_BAND_LIPSCHITZ
    )
    checkpoint = load_checkpoint(ckpt)
    ours = reconstruct(checkpoint.model, checkpoint.info, POSE, BETAS, TRANSL, 64)
    assert ours.evaluated == served.grid_queries  # the same plan, band decisions and nodes
    # The ONNX and torch SDFs differ by < 1e-6 m: a node that close to 0 may flip the cases of its 8
    # cubes (a different triangulation through the same point), so faces compare by count and place.
    faces = len(served.mesh.faces)
    assert faces > 1000 and abs(len(ours.mesh.faces) - faces) <= 1e-3 * faces
    to_ours, index = _nearest(served.mesh.vertices, ours.mesh.vertices)
    assert to_ours.max() < 1e-4 and _nearest(ours.mesh.vertices, served.mesh.vertices)[0].max() < 1e-4
    (glb,) = trimesh.load(io.BytesIO(served.glb), file_type="glb", process=False).geometry.values()
    assert np.array_equal(glb.vertices, served.mesh.vertices)
    cosine = (glb.vertex_normals * ours.mesh.vertex_normals[index]).sum(axis=1)
    assert np.median(cosine) > 1 - 1e-6 and cosine.min() > 0.99  # f_norm's normals at the same points


def test_no_surface_is_an_empty_mesh_that_scores_inf(tiny: tuple[Path, Path]) -> None:
    checkpoint = load_checkpoint(tiny[0])
    with torch.no_grad():
        checkpoint.model.sdf_net.mlp.out.bias += 10.0  # everywhere outside
    rec = reconstruct(checkpoint.model, checkpoint.info, POSE, BETAS, TRANSL, 32)
    assert len(rec.mesh.faces) == 0 and rec.evaluated > 0
    metrics = evaluate_meshes(rec.mesh, trimesh.creation.icosphere(), n_surface=100, n_volume=100)
    assert np.isinf(metrics.p2s_mm) and metrics.iou == 0.0 and metrics.ghost_components == 0


def test_extract_meshes_an_exact_sphere_in_world_units() -> None:
    """The shared mesher on an exact SDF: outward, metric, normals from the callable or the faces."""
    centre, radius = np.array([0.2, 1.0, -0.1]), 0.4
    joints = centre + np.array([[-0.3, -0.3, -0.3], [0.3, 0.3, 0.3]])
    plan = plan_grid(joints, 0.2, 96)

    def sdf(p: np.ndarray) -> np.ndarray:
        return (np.linalg.norm(p - centre, axis=1) - radius).astype(np.float32)

    def radial(v: np.ndarray) -> np.ndarray:
        return 3.0 * (v - centre)  # not unit: extract normalises

    for normals in (radial, None):
        surface = extract(plan, sdf, normals, BAND_LIPSCHITZ, FINE_BAND_LIPSCHITZ)
        mesh = trimesh.Trimesh(surface.mesh.vertices, surface.mesh.faces, process=False)
        assert mesh.is_watertight and mesh.volume == pytest.approx(4 / 3 * np.pi * radius**3, rel=0.01)
        assert np.abs(np.linalg.norm(mesh.vertices - centre, axis=1) - radius).max() < 1e-3
        out = (mesh.vertices - centre) / radius
        assert (surface.normals * out).sum(axis=1).min() > (0.9999 if normals else 0.95)
        assert surface.grid_queries < plan.node_count / 3
