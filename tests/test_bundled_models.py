"""The bundled models mesh every viewer preset whole: no floating fragment, no ghost surface.

Each bundled ONNX model is served as the server does (the one mesher, 256³, network normals) on
every preset of the viewer, and its mesh is scored against the synthetic subject's ground-truth
scan of that pose (docs/metrics.md).
"""

import json

import numpy as np
import pytest
import trimesh
from viewer_presets import viewer_presets

from ngif_serve.grid import plan_grid
from ngif_serve.model_file import read_model
from ngif_serve.pipeline import extract
from ngif_serve.runtime import Body, ModelRuntime
from ngif_serve.settings import BAND_LIPSCHITZ, FINE_BAND_LIPSCHITZ, default_model_path
from ngif_train.body.mannequin import load_mannequin
from ngif_train.evaluation.metrics import component_labels, evaluate_meshes
from ngif_train.synth.scan import body_parts
from ngif_train.synth.subject import scan_frame

BUNDLED = {"dress": default_model_path(), "tight": default_model_path().with_name("tight.onnx")}


def _no_deadline() -> None:
    """Bundled-model checks run without a deadline."""


@pytest.fixture(scope="module")
def body():
    return load_mannequin()


@pytest.mark.slow
@pytest.mark.parametrize("garment", sorted(BUNDLED))
def test_bundled_model_meshes_every_preset_whole(garment: str, body) -> None:
    path = BUNDLED[garment]
    assert path.is_file(), f"{path} missing: export the bundled {garment} model (docs/evaluation.md)"
    model, info = read_model(path)
    runtime = ModelRuntime(model, info, threads=2, chunk_points=16384)
    parts = body_parts(body.faces)
    report = {}
    for name, pose in viewer_presets().items():
        served = Body.of(pose.tolist(), [0.0] * 10, [0.0, 0.0, 0.0])
        plan = plan_grid(runtime.joints(served), info.bounds_margin, 256)
        surface = extract(
            plan,
            lambda p, b=served: runtime.sdf(b, p, _no_deadline),
            None,
            BAND_LIPSCHITZ,
            FINE_BAND_LIPSCHITZ,
        )
        mesh = trimesh.Trimesh(surface.mesh.vertices, surface.mesh.faces, process=False)
        labels = component_labels(mesh)
        area = np.bincount(labels, weights=mesh.area_faces)
        truth = scan_frame(body, parts, pose, np.zeros(3), garment, seed=0)
        metrics = evaluate_meshes(mesh, truth, n_surface=50_000, n_volume=100_000)
        report[name] = (area.max() / area.sum(), metrics.ghost_pct, metrics.p2s_mm)
        assert area.max() >= 0.99 * area.sum(), f"{garment} {name}: floating fragments ({report[name]})"
        assert metrics.ghost_pct <= 1.0, f"{garment} {name}: ghost surface ({report[name]})"
    print(json.dumps(report))
