"""The bundled models mesh the viewer presets whole: no floating fragment, no ghost surface.

Each bundled ONNX model is served through the server's own pipeline (256³) on every preset of
the viewer, and its mesh is scored against the synthetic subject's ground-truth scan of that pose
(docs/metrics.md): the largest component holds ≥ 99 % of the area and ≤ 1 % of the area lies
farther than 2 cm from the truth. Presets that the bundled models do not mesh that well yet are
strict expected failures (docs/evaluation.md has their figures): when one starts passing, the
test says so.
"""

import math
from functools import cache

import numpy as np
import pytest
import trimesh
from bundled import COATS, EXPORTS
from viewer_presets import viewer_presets

from ngif_serve.engine.model_file import read_model
from ngif_serve.engine.pipeline import Meshing
from ngif_serve.engine.runtime import Body, ModelRuntime
from ngif_serve.engine.timing import Deadline, StageTimer
from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.parts import body_parts
from ngif_train.evaluation.metrics import component_labels, evaluate_meshes
from ngif_train.synth.subject import scan_frame

BUNDLED = EXPORTS
# (garment, preset) → why it is not yet whole (measured at 256³, docs/evaluation.md)
NOT_YET = {
    ("dress", "Sit"): "the dress carved away under the hands (the prior gives it their weights): ghost 3.6 %",
    ("none", "Wave"): "a sheet inside the raised shoulder that the body fill misses: ghost area 1.4 %",
}
CASES = [
    pytest.param(g, p, marks=pytest.mark.xfail(strict=True, reason=NOT_YET[g, p]))
    if (g, p) in NOT_YET
    else (g, p)
    for g in sorted(BUNDLED)
    for p in ("T-pose", "A-pose", "Walk", "Wave", "Sit")
]


@cache
def _runtime(garment: str) -> ModelRuntime:
    path = BUNDLED[garment]
    assert path.is_file(), f"{path} missing: export the bundled {garment} model (docs/evaluation.md)"
    model, info = read_model(path)
    return ModelRuntime(model, info, threads=2, chunk_points=16384)


@cache
def _body():
    body = load_mannequin()
    return body, body_parts(body.faces)


@pytest.mark.slow
@pytest.mark.parametrize(("garment", "preset"), CASES)
def test_bundled_model_meshes_the_preset_whole(garment: str, preset: str) -> None:
    runtime = _runtime(garment)
    pose = viewer_presets()[preset]
    served = Body.of(pose.tolist(), [0.0] * 10, [0.0, 0.0, 0.0])
    served_mesh = Meshing(256).surface(runtime, served, "mesh", Deadline(math.inf), StageTimer())[0].mesh
    mesh = trimesh.Trimesh(served_mesh.vertices, served_mesh.faces, process=False)
    area = np.bincount(component_labels(mesh), weights=mesh.area_faces)
    body, parts = _body()
    truth = scan_frame(body, parts, pose, np.zeros(3), garment, seed=0, coat=COATS[garment])
    metrics = evaluate_meshes(mesh, truth, n_surface=50_000, n_volume=100_000)
    assert area.max() >= 0.99 * area.sum(), f"floating fragments: largest part {area.max() / area.sum():.3f}"
    assert metrics.ghost_pct <= 1.0, f"ghost surface: {metrics.ghost_pct:.2f} % of the area"
