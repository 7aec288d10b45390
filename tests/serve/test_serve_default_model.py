"""The bundled default model (a real trained Neural-GIF): it serves, and extraction loses no surface."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
import trimesh
from bundled import EXPORTS
from fake_model import POSES
from serve_helpers import ServerProcess, animate, call, validate_glb
from test_serve_extraction import components, dense_mesh, field_fn, plan_for
from viewer_presets import viewer_presets

from ngif_serve.api.settings import Settings, default_model_path
from ngif_serve.engine.cavities import fill_cavities
from ngif_serve.engine.extraction import sample_sdf
from ngif_serve.engine.meshing import Mesh, extract_mesh
from ngif_serve.engine.model_file import read_model
from ngif_serve.engine.runtime import Body, ModelRuntime

pytestmark = pytest.mark.slow  # the bundled model's real network on dense grids


@pytest.fixture(scope="module")
def runtime() -> ModelRuntime:
    path = default_model_path()
    assert path.is_file(), f"{path} missing: export the default model (README)"
    model, info = read_model(path)
    return ModelRuntime(model, info, threads=2, chunk_points=65536)


@pytest.mark.parametrize("pose", ["t_pose", "a_pose", "walk"])
def test_sparse_equals_dense_on_the_real_model(runtime: ModelRuntime, pose: str) -> None:
    """Poses like the training motions. A learned SDF is no true distance: |∇sdf| reaches tens near
    its small spurious fragments (docs/api.md), so far outside training a band may miss those."""
    body = Body.of(POSES[pose], [0.0] * 10, [0.0, 0.0, 0.0])
    plan = plan_for(runtime, body, 96)
    sdf = field_fn(runtime, body)
    settings = Settings()
    field = sample_sdf(plan, sdf, settings.band_lipschitz, settings.fine_band_lipschitz)  # as served
    sparse = extract_mesh(plan, field.values, field.cell_mask)
    dense = dense_mesh(plan, sdf)
    assert field.queries < plan.node_count / 2  # at 96³ two coarse levels; bench/ measures 256³
    assert components(sparse) == components(dense)
    a = trimesh.Trimesh(sparse.vertices, sparse.faces)
    b = trimesh.Trimesh(dense.vertices, dense.faces)
    assert abs(a.volume - b.volume) <= 1e-3 * b.volume  # same enclosed volume: mesh IoU ≥ 0.999
    assert len(sparse.faces) == len(dense.faces)


def test_sparse_equals_dense_at_256_on_the_real_model(runtime: ModelRuntime) -> None:
    """At full resolution the served extraction (finest-level bound 1 where the field is not steep)
    still finds every spurious speck of the learned field: the meshes are identical."""
    body = Body.of(POSES["walk"], [0.0] * 10, [0.0, 0.0, 0.0])
    plan = plan_for(runtime, body, 256)
    sdf = field_fn(runtime, body)
    settings = Settings()
    field = sample_sdf(plan, sdf, settings.band_lipschitz, settings.fine_band_lipschitz)
    sparse, dense = extract_mesh(plan, field.values, field.cell_mask), dense_mesh(plan, sdf)
    assert 257**3 / field.queries >= 30
    np.testing.assert_array_equal(sparse.faces, dense.faces)
    np.testing.assert_allclose(sparse.vertices, dense.vertices, atol=1e-6)


@pytest.mark.parametrize("garment", sorted(EXPORTS))
def test_phases_keep_every_bundled_models_served_meshes(garment: str) -> None:
    """On every viewer preset of every bundled model at 128³, evaluating corners in phases serves
    the mesh (cavities filled) of evaluating every corner from fewer queries: face for face, but
    for at most one speck of a single grid node (8 faces) where the field is steeper than the
    bound (dress Sit: a node 0.65 voxel inside next to one 3 voxels outside; docs/benchmarks.md)."""
    model, info = read_model(EXPORTS[garment])
    runtime = ModelRuntime(model, info, threads=2, chunk_points=1024)
    settings = Settings()
    lost = 0
    for name, pose in viewer_presets().items():
        body = Body.of(pose.tolist(), list(info.default_betas), [0.0, 0.0, 0.0])
        plan = plan_for(runtime, body, 128)
        fields = [
            sample_sdf(
                plan,
                field_fn(runtime, body),
                settings.band_lipschitz,
                settings.fine_band_lipschitz,
                phased=flag,
            )
            for flag in (True, False)
        ]
        assert fields[0].queries < 0.95 * fields[1].queries, name
        phased, whole = (fill_cavities(extract_mesh(plan, f.values, f.cell_mask), plan) for f in fields)
        if len(phased.faces) == len(whole.faces):
            np.testing.assert_array_equal(phased.faces, whole.faces, err_msg=name)
            np.testing.assert_allclose(phased.vertices, whole.vertices, atol=1e-6, err_msg=name)
            continue
        kept, every = _parts(phased), _parts(whole)
        for faces, centre in kept:  # each part served is one of the whole set's
            assert any(f == faces and np.abs(c - centre).max() < 1e-5 for f, c in every), name
        missing = [f for f, c in every if not any(f == k and np.abs(c - x).max() < 1e-5 for k, x in kept)]
        assert all(f == 8 for f in missing), (name, missing)
        lost += len(missing)
    assert lost <= 1


def _parts(mesh: Mesh) -> list[tuple[int, np.ndarray]]:
    """(faces, mean vertex) of each connected part of ``mesh``."""
    parts = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).split(only_watertight=False)
    return [(len(part.faces), part.vertices.mean(axis=0)) for part in parts]


def test_default_model_serves_a_clothed_body(tmp_path: Path) -> None:
    srv = ServerProcess(tmp_path)  # no --model: the bundled one
    try:
        assert call(srv.port, "GET", "/v2/models/ngif").json()["name"] == "ngif"
        for pose in ("a_pose", "walk"):
            reply = animate(srv.port, POSES[pose], resolution=128)
            assert reply.status == 200, reply.body[:300]
            mesh = trimesh.load(io.BytesIO(reply.body), file_type="glb", force="mesh")
            height = np.ptp(mesh.vertices[:, 1])
            assert len(mesh.vertices) > 5000 and 1.3 < height < 2.2, (len(mesh.vertices), height)
            path = tmp_path / f"{pose}.glb"
            path.write_bytes(reply.body)
            report = validate_glb(path)
            assert report["errors"] == 0, report["messages"]
    finally:
        srv.stop()
