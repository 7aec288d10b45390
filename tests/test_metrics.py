"""Mesh metrics against hand-computed cases on fine icospheres (sagitta ≈ 0.1 mm at r = 0.5 m)."""

import math

import numpy as np
import pytest
import trimesh

from ngif_train.evaluation.metrics import (
    MeshMetrics,
    component_labels,
    evaluate_meshes,
    inside,
    point_to_mesh_distance,
)
from ngif_train.evaluation.table import metrics_table

R = 0.5
FAST = {"n_surface": 20_000, "n_volume": 200_000}


def _sphere(radius: float = R, offset: float = 0.0) -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=5, radius=radius).apply_translation((offset, 0.0, 0.0))


def test_identical_meshes_score_perfectly() -> None:
    s = _sphere()
    m = evaluate_meshes(s, s, **FAST)
    assert m.p2s_mm < 1e-6 and m.s2p_mm < 1e-6 and m.chamfer_mm < 1e-6
    assert m.iou == 1.0 and m.fscore == 100.0
    assert m.ghost_pct == 0.0 and m.ghost_components == 0


@pytest.mark.parametrize(("gap_mm", "fscore"), [(5.0, 100.0), (20.0, 0.0)])
def test_concentric_spheres(gap_mm: float, fscore: float) -> None:
    outer = R + gap_mm / 1000
    m = evaluate_meshes(_sphere(), _sphere(outer), fscore_threshold=0.01, **FAST)
    assert m.p2s_mm == pytest.approx(gap_mm, abs=0.3)  # |r1 − r2|
    assert m.s2p_mm == pytest.approx(gap_mm, abs=0.3)
    assert m.chamfer_mm == pytest.approx(0.5 * (m.p2s_mm + m.s2p_mm))
    assert m.iou == pytest.approx((R / outer) ** 3, abs=0.005)
    assert m.fscore == fscore


@pytest.mark.slow
def test_offset_spheres() -> None:
    d = 0.25
    m = evaluate_meshes(_sphere(offset=d), _sphere(), n_surface=100_000, n_volume=400_000)
    # Lens of two radius-r balls at distance d: V = π (4r + d)(2r − d)² / 12.
    lens = math.pi * (4 * R + d) * (2 * R - d) ** 2 / 12
    assert m.iou == pytest.approx(lens / (2 * 4 / 3 * math.pi * R**3 - lens), abs=0.005)  # 0.4629 ± 0.001
    # Area-uniform on one sphere, u = cos θ is uniform, |p − c|² = r² + d² + 2rdu; the distance to
    # the other sphere is |s − r|, and the mean (1/2rd)∫_{r−d}^{r+d} |s − r| s ds = d/2 for d ≤ r.
    # Monte-Carlo standard error at 100k samples ≈ 0.23 mm.
    assert m.p2s_mm == pytest.approx(1000 * d / 2, abs=1.0)
    assert m.s2p_mm == pytest.approx(1000 * d / 2, abs=1.0)


def test_distance_is_to_triangles_not_vertices() -> None:
    tri = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], process=False)
    d = point_to_mesh_distance(np.array([[0.25, 0.25, 0.1], [2.0, 0.0, 0.0]]), tri)
    np.testing.assert_allclose(d, [0.1, 1.0], atol=1e-12)


def test_inside_survives_a_hole() -> None:
    s = _sphere()
    holed = trimesh.Trimesh(s.vertices, s.faces[20:], process=False)
    assert inside(holed, np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.3], [0.0, 0.0, 0.6]])).tolist() == [
        True,
        True,
        False,
    ]


@pytest.mark.slow
def test_empty_prediction_and_determinism() -> None:
    empty = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    m = evaluate_meshes(empty, _sphere(), **FAST)
    assert math.isinf(m.p2s_mm) and math.isinf(m.chamfer_mm) and m.iou == 0.0 and m.fscore == 0.0
    assert m.ghost_pct == 0.0 and m.ghost_components == 0
    with pytest.raises(ValueError, match="ground-truth"):
        evaluate_meshes(_sphere(), empty)
    a, b = _sphere(offset=0.1), _sphere()
    assert evaluate_meshes(a, b, seed=3, **FAST) == evaluate_meshes(a, b, seed=3, **FAST)
    assert evaluate_meshes(a, b, seed=4, **FAST) != evaluate_meshes(a, b, seed=3, **FAST)


def test_table_means_per_group_and_overall() -> None:
    def metrics(x: float) -> MeshMetrics:
        return MeshMetrics(
            p2s_mm=x, s2p_mm=x, chamfer_mm=x, iou=x / 10, fscore=10 * x, ghost_pct=x / 2, ghost_components=x
        )

    table = metrics_table([("walk", metrics(1.0)), ("walk", metrics(3.0)), ("jump", metrics(8.0))])
    lines = table.splitlines()
    assert lines[0].startswith("| motion | frames | P2S (mm) |")
    assert lines[0].endswith("| Ghost (%) | Ghost parts |")
    assert lines[2] == "| walk | 2 | 2.00 | 2.00 | 2.00 | 0.200 | 20.00 | 1.00 | 2.00 |"
    assert lines[3] == "| jump | 1 | 8.00 | 8.00 | 8.00 | 0.800 | 80.00 | 4.00 | 8.00 |"
    assert lines[4] == "| **all** | 3 | 4.00 | 4.00 | 4.00 | 0.400 | 40.00 | 2.00 | 4.00 |"


def test_detached_blob_is_ghost_area_and_one_ghost_component() -> None:
    """A small sphere 10 cm off the ground-truth sphere: all its area is ghost, and it is the only
    component that does not touch; the true sphere alone has neither."""
    gt = _sphere()
    blob = _sphere(radius=0.1, offset=R + 0.1 + 0.1)
    pred = trimesh.util.concatenate([_sphere(), blob])
    m = evaluate_meshes(pred, gt, **FAST)
    share = 100 * blob.area / pred.area  # 3.85 %; Monte-Carlo standard error ≈ 0.14 % at 20k samples
    assert m.ghost_pct == pytest.approx(share, abs=0.5)
    assert m.ghost_components == 1
    assert len(np.unique(component_labels(pred))) == 2
    alone = evaluate_meshes(_sphere(), gt, **FAST)
    assert alone.ghost_pct == 0.0 and alone.ghost_components == 0


def test_components_join_at_coincident_vertices() -> None:
    """Two triangles that share a corner only by position (unmerged vertices) are one component."""
    tri = trimesh.Trimesh(
        [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 0], [-1, 0, 0], [0, -1, 0], [5, 5, 5], [6, 5, 5], [5, 6, 5]],
        [[0, 1, 2], [3, 4, 5], [6, 7, 8]],
        process=False,
    )
    labels = component_labels(tri)
    assert labels[0] == labels[1] != labels[2]
