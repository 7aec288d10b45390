"""GLB encoding, decoding with trimesh, the Khronos validator, mesh normals, the unit-normal guard."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import trimesh
from serve_helpers import validate_glb

from ngif_serve.engine.glb import encode_glb
from ngif_serve.engine.meshing import Mesh, mesh_vertex_normals, unit_normals


def tetra() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.uint32)
    n = v - v.mean(axis=0)
    return v, unit_normals(n, n), f


def test_roundtrip_with_trimesh() -> None:
    v, n, f = tetra()
    scene = trimesh.load(io.BytesIO(encode_glb(v, n, f, {"k": "v"})), file_type="glb", process=False)
    mesh = next(iter(scene.geometry.values()))
    np.testing.assert_allclose(mesh.vertices, v)
    np.testing.assert_array_equal(mesh.faces, f)
    np.testing.assert_allclose(mesh.vertex_normals, n, atol=1e-6)


def test_validator_passes_ours_and_catches_a_zero_normal(tmp_path: Path) -> None:
    v, n, f = tetra()
    (tmp_path / "ok.glb").write_bytes(encode_glb(v, n, f))
    assert validate_glb(tmp_path / "ok.glb")["errors"] == 0
    bad = n.copy()
    bad[0] = 0
    (tmp_path / "bad.glb").write_bytes(encode_glb(v, bad, f))
    report = validate_glb(tmp_path / "bad.glb")
    assert report["errors"] > 0 and any("NON_UNIT" in m for m in report["messages"])


def test_unit_normals_guard() -> None:
    candidate = np.array([[0, 0, 2], [0, 0, 0], [np.nan, 1, 0], [np.inf, 0, 0], [0, 0, 0]], np.float32)
    fallback = np.array([[1, 0, 0], [3, 0, 0], [0, 0, -1], [0, 1, 0], [0, 0, 0]], np.float64)
    out = unit_normals(candidate, fallback)
    np.testing.assert_allclose(out, [[0, 0, 1], [1, 0, 0], [0, 0, -1], [0, 1, 0], [0, 1, 0]])
    assert out.dtype == np.float32


def test_mesh_vertex_normals_sum_each_vertexs_area_weighted_face_normals() -> None:
    sphere = trimesh.creation.icosphere(3)
    sphere.vertices[:, 0] *= 1.5  # faces of unequal areas
    mesh = Mesh(sphere.vertices.astype(np.float32), sphere.faces.astype(np.uint32))
    tri = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    expected = np.zeros((len(mesh.vertices), 3))
    for face, normal, area in zip(tri.faces, tri.face_normals, tri.area_faces, strict=True):
        expected[face] += 2 * area * normal
    np.testing.assert_allclose(mesh_vertex_normals(mesh), expected, rtol=1e-5, atol=1e-9)
