"""Coarse-to-fine narrow-band extraction loses no surface: it equals the dense grid's mesh.

Equality is checked face for face (same faces, vertices within 1e-6 m), which is stronger than a
mesh IoU ≥ 0.999 and implies the same connected components; components are counted as well.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh
from fake_model import POSES

from ngif_serve.api.settings import Settings
from ngif_serve.engine import extraction
from ngif_serve.engine.extraction import (
    CORNERS,
    ROLE_PHASES,
    SampledField,
    _no_sign_change,
    crossed_corners,
    sample_sdf,
)
from ngif_serve.engine.grid import GridPlan, plan_grid
from ngif_serve.engine.meshing import EmptySurfaceError, Mesh, extract_mesh
from ngif_serve.engine.model_file import read_model
from ngif_serve.engine.runtime import Body, ModelRuntime


@pytest.fixture(scope="module")
def runtime(fake_model: Path) -> ModelRuntime:
    model, info = read_model(fake_model)
    return ModelRuntime(model, info, threads=2, chunk_points=65536)


def field_fn(runtime: ModelRuntime, body: Body):
    return lambda points: runtime.sdf(body, points, lambda: None)


def plan_for(runtime: ModelRuntime, body: Body, resolution: int) -> GridPlan:
    return plan_grid(runtime.joints(body), runtime.info.bounds_margin, resolution)


def dense_mesh(plan: GridPlan, sdf) -> Mesh:
    return extract_mesh(plan, plan.dense(sdf), None)


def components(mesh: Mesh) -> int:
    return len(trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).split(only_watertight=False))


@pytest.mark.parametrize(
    ("pose", "resolution"),
    [
        pytest.param("t_pose", 128, marks=pytest.mark.slow),
        ("a_pose", 96),
        ("walk", 96),
        pytest.param("turned_sitting", 128, marks=pytest.mark.slow),
    ],
)
def test_sparse_equals_dense(runtime: ModelRuntime, pose: str, resolution: int) -> None:
    body = Body.of(POSES[pose], [0.0] * 10, [0.1, -0.05, 0.2])
    plan = plan_for(runtime, body, resolution)
    sdf = field_fn(runtime, body)
    field = sample_sdf(plan, sdf)
    sparse = extract_mesh(plan, field.values, field.cell_mask)
    dense = dense_mesh(plan, sdf)
    assert field.queries < plan.node_count / 3
    np.testing.assert_array_equal(sparse.faces, dense.faces)
    np.testing.assert_allclose(sparse.vertices, dense.vertices, atol=1e-6)
    assert components(sparse) == components(dense)
    assert trimesh.Trimesh(sparse.vertices, sparse.faces, process=False).is_watertight


def test_crossed_corners_counts_each_corner_of_the_crossed_cells_once() -> None:
    values = np.ones((4, 4, 4), np.float32)
    values[1, 1, 1] = -1  # the 8 cells around it are crossed: their corners are the 3³ block
    assert crossed_corners(values) == 27
    values[0, 0, 0] = np.nan  # that cell has an unevaluated corner; (0,0,0) is no other cell's corner
    assert crossed_corners(values) == 26


def test_the_band_evaluates_the_dense_meshs_minimum_and_little_more(runtime: ModelRuntime) -> None:
    """The served band evaluates every corner of every cell the dense mesh crosses (it gives the
    same mesh), and its other queries (coarse levels, cells near the surface) add little more."""
    body = Body.of(POSES["a_pose"], [0.0] * 10, [0.0] * 3)
    plan = plan_for(runtime, body, 128)
    sdf = field_fn(runtime, body)
    minimum = crossed_corners(plan.dense(sdf))
    settings = Settings()
    field = sample_sdf(plan, sdf, settings.band_lipschitz, settings.fine_band_lipschitz)
    assert crossed_corners(field.values) == minimum
    assert minimum < field.queries < 3 * minimum


def test_sign_change_rule_misses_thin_parts(runtime: ModelRuntime) -> None:
    """The fake has thin parts (1.2 cm finger plates): the sign-change-only rule loses some, ours not."""
    body = Body.of(POSES["a_pose"], [0.0] * 10, [0.0] * 3)
    plan = plan_for(runtime, body, 128)
    sdf = field_fn(runtime, body)
    dense = dense_mesh(plan, sdf)
    naive = sample_sdf(plan, sdf, lipschitz=0.0, fine_lipschitz=0.0, close=False)
    naive_mesh = extract_mesh(plan, naive.values, naive.cell_mask)
    assert len(naive_mesh.faces) < len(dense.faces)


def test_surface_closure_recovers_what_a_tight_bound_culls(runtime: ModelRuntime) -> None:
    body = Body.of(POSES["walk"], [0.0] * 10, [0.0] * 3)
    plan = plan_for(runtime, body, 96)
    sdf = field_fn(runtime, body)
    dense = dense_mesh(plan, sdf)
    for close, equal in ((False, False), (True, True)):
        field = sample_sdf(plan, sdf, fine_lipschitz=0.3, close=close)
        faces = extract_mesh(plan, field.values, field.cell_mask).faces
        assert (faces.shape == dense.faces.shape and np.array_equal(faces, dense.faces)) is equal


def test_queries_vs_dense_at_256(runtime: ModelRuntime) -> None:
    body = Body.of(POSES["t_pose"], [0.0] * 10, [0.0] * 3)
    plan = plan_for(runtime, body, 256)
    field = sample_sdf(plan, field_fn(runtime, body))
    assert 257**3 / field.queries >= 30  # the goal's baseline: a dense 256³ grid
    assert plan.node_count / field.queries >= 8  # even against a dense grid over the same tight box
    assert max(plan.cells) == 256


def test_phased_corners_mesh_the_same_cells_with_fewer_queries(runtime: ModelRuntime) -> None:
    """Evaluating corners in phases skips only cells that cannot cross the surface: the crossed
    cells, their values and the mesh are those of evaluating every corner at once, from a subset of
    its nodes, with fewer queries at every level below the top, on the fake body and on a field
    with a steep speck."""

    def speck(p: np.ndarray) -> np.ndarray:
        sphere = np.linalg.norm(p, axis=1) - 0.2
        return np.minimum(sphere, 3.0 * (np.linalg.norm(p - np.array([0.31, 0.013, 0.007]), axis=1) - 0.008))

    body = Body.of(POSES["t_pose"], [0.0] * 10, [0.0] * 3)
    cases = [
        (plan_for(runtime, body, 256), field_fn(runtime, body)),
        (
            plan_grid(np.array([[-0.3, -0.3, -0.3], [0.3, 0.3, 0.3]]), 0.1, 128),
            lambda p: speck(p).astype(np.float32),
        ),
    ]
    settings = Settings()
    for plan, sdf in cases:
        phased, whole = (
            sample_sdf(plan, sdf, settings.band_lipschitz, settings.fine_band_lipschitz, phased=flag)
            for flag in (True, False)
        )
        crossed = _crossed_mask(whole)
        np.testing.assert_array_equal(_crossed_mask(phased), crossed)
        assert not (phased.cell_mask & ~whole.cell_mask).any()  # cells it meshes, none new
        meshed = _corner_nodes(crossed)  # equal but for the last bits of a batched evaluation
        np.testing.assert_allclose(
            phased.values.reshape(-1)[meshed], whole.values.reshape(-1)[meshed], atol=1e-6
        )
        a, b = (extract_mesh(plan, f.values, f.cell_mask) for f in (phased, whole))
        np.testing.assert_array_equal(a.faces, b.faces)
        np.testing.assert_allclose(a.vertices, b.vertices, atol=1e-6)
        assert not (~np.isnan(phased.values) & np.isnan(whole.values)).any()  # a subset of its nodes
        assert phased.queries_per_level[0] == whole.queries_per_level[0]  # the top level is whole
        for level in range(1, len(whole.queries_per_level)):
            assert phased.queries_per_level[level] < 0.95 * whole.queries_per_level[level]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_phases_equal_every_corner_on_fields_that_keep_the_bound(seed: int) -> None:
    """Unions of random spheres and thin shells (true distances, gradient norm 1) at 128³: the
    phased band crosses the same cells with the same values as evaluating every corner, from
    fewer queries (40 seeds tried by hand: all equal, 9–10 % fewer)."""
    rng = np.random.default_rng(seed)
    centres, radii = rng.uniform(-0.25, 0.25, (12, 3)), rng.uniform(0.004, 0.08, 12)
    shells = rng.random(12) < 0.3  # |‖p − c‖ − r| − 2 mm: thin shells, two surfaces a few voxels apart

    def sdf(p: np.ndarray) -> np.ndarray:
        d = np.linalg.norm(p[:, None, :] - centres[None], axis=-1) - radii[None]
        d = np.where(shells[None], np.abs(d) - 0.002, d)
        return d.min(axis=1).astype(np.float32)

    plan = plan_grid(np.array([[-0.3, -0.3, -0.3], [0.3, 0.3, 0.3]]), 0.05, 128)
    settings = Settings()
    phased, whole = (
        sample_sdf(plan, sdf, settings.band_lipschitz, settings.fine_band_lipschitz, phased=flag)
        for flag in (True, False)
    )
    crossed = _crossed_mask(whole)
    np.testing.assert_array_equal(_crossed_mask(phased), crossed)
    meshed = _corner_nodes(crossed)
    np.testing.assert_array_equal(phased.values.reshape(-1)[meshed], whole.values.reshape(-1)[meshed])
    assert phased.queries < 0.95 * whole.queries


@pytest.mark.parametrize("seed", [0, 2, 3])
def test_a_coarser_top_level_keeps_the_specks_of_a_finer_one(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Eight cones of slope 2–5 (steeper than the band's bound) and radius 3–12 mm beside a sphere,
    128³: the served 16-cell top level, with its wider band, crosses the same cells with the same
    values as a 32-cell top level with the band's own bound, from fewer queries; with that bound
    the 16-cell level loses specks (in these seeds; 9 of 12 lose none)."""
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(8, 3))
    centres = directions / np.linalg.norm(directions, axis=1, keepdims=True) * rng.uniform(0.24, 0.36, (8, 1))
    slopes, radii = rng.uniform(2.0, 5.0, 8), rng.uniform(0.003, 0.012, 8)

    def sdf(p: np.ndarray) -> np.ndarray:
        cones = slopes[None] * (np.linalg.norm(p[:, None] - centres[None], axis=-1) - radii[None])
        return np.minimum(np.linalg.norm(p, axis=1) - 0.2, cones.min(axis=1)).astype(np.float32)

    def sampled(coarse_cells: int) -> SampledField:
        plan = plan_grid(np.array([[-0.3, -0.3, -0.3], [0.3, 0.3, 0.3]]), 0.1, 128, coarse_cells)
        return sample_sdf(plan, sdf, settings.band_lipschitz, settings.fine_band_lipschitz)

    settings = Settings()
    served = sampled(16)
    monkeypatch.setattr(extraction, "TOP_BAND_FACTOR", 1.0)
    finer, plain = sampled(32), sampled(16)
    crossed = _crossed_mask(finer)
    np.testing.assert_array_equal(_crossed_mask(served), crossed)
    meshed = _corner_nodes(crossed)
    np.testing.assert_array_equal(served.values.reshape(-1)[meshed], finer.values.reshape(-1)[meshed])
    assert served.queries < 0.8 * finer.queries
    assert _crossed_mask(plain).sum() < crossed.sum()


def test_a_settled_cell_never_changes_sign() -> None:
    """The finest level's rule on random cells of true distance fields (gradient norm 1): known
    corners that settle a cell leave no sign change among all its corners, and the rule settles
    a good share of the cells the corners do not cross."""
    rng = np.random.default_rng(0)
    voxel, count = 0.01, 20000
    origins = rng.uniform(-0.1, 0.1, (count, 3))
    centres, radii = rng.uniform(-0.1, 0.1, (count, 3)), rng.uniform(0.0, 0.1, count)
    octants = rng.integers(0, 8, count)
    roles = np.arange(8)[:, None] ^ octants[None, :]  # [r, M]: the corner at role r
    points = origins[None] + CORNERS[roles] * voxel  # [r, M, 3]
    values = (np.linalg.norm(points - centres[None], axis=-1) - radii[None]).astype(np.float32)
    crosses = (values.min(axis=0) <= 0) & (values.max(axis=0) >= 0)
    rule = _no_sign_change(np.full(count, voxel))  # a bound of 1
    known = [0]
    for phase in ROLE_PHASES[:-1]:
        known = known + phase
        settled = rule(values[known], known, np.arange(count))
        assert not (settled & crosses).any()
        assert settled.sum() > 0.3 * (~crosses).sum()


def _crossed_mask(field: SampledField) -> np.ndarray:
    """``field.cell_mask`` (at each cell's far corner) where the cell's corners change sign."""
    far = np.argwhere(field.cell_mask)
    values = np.stack([field.values[tuple((far - corner).T)] for corner in CORNERS])
    crossed = np.zeros_like(field.cell_mask)
    crossed[tuple(far[(values.min(axis=0) <= 0) & (values.max(axis=0) >= 0)].T)] = True
    return crossed


def _corner_nodes(cell_mask: np.ndarray) -> np.ndarray:
    """Linear indices of every corner of the cells ``cell_mask`` marks (at their far corner)."""
    far = np.argwhere(cell_mask)
    corners = far[None, :, :] - CORNERS[:, None, :]
    return np.ravel_multi_index(corners.reshape(-1, 3).T, cell_mask.shape)


@pytest.mark.slow
def test_sparse_equals_dense_at_256(runtime: ModelRuntime) -> None:
    body = Body.of(POSES["walk"], [0.0] * 10, [0.0] * 3)
    plan = plan_for(runtime, body, 256)
    sdf = field_fn(runtime, body)
    field = sample_sdf(plan, sdf)
    sparse, dense = extract_mesh(plan, field.values, field.cell_mask), dense_mesh(plan, sdf)
    np.testing.assert_array_equal(sparse.faces, dense.faces)  # identical meshes: IoU 1, same components
    np.testing.assert_allclose(sparse.vertices, dense.vertices, atol=1e-6)


@pytest.mark.parametrize(("slope", "radius"), [(1.8, 0.004), (3.0, 0.008)])
def test_steep_cells_keep_the_coarse_bound(slope: float, radius: float) -> None:
    """A small speck steeper than the finest level's bound (a learned SDF's spurious fragment):
    the served extraction keeps it, as the dense grid does; without the steep-cell rule the
    finest level's tight bound culls it."""

    def sdf(p: np.ndarray) -> np.ndarray:
        sphere = np.linalg.norm(p, axis=1) - 0.2
        speck = slope * (np.linalg.norm(p - np.array([0.31, 0.013, 0.007]), axis=1) - radius)
        return np.minimum(sphere, speck).astype(np.float32)

    plan = plan_grid(np.array([[-0.3, -0.3, -0.3], [0.3, 0.3, 0.3]]), 0.1, 128)
    settings = Settings()
    served = sample_sdf(plan, sdf, settings.band_lipschitz, settings.fine_band_lipschitz)
    plain = sample_sdf(plan, sdf, settings.band_lipschitz, settings.fine_band_lipschitz, steep_slope=math.inf)
    dense = dense_mesh(plan, sdf)
    assert components(dense) == 2
    assert components(extract_mesh(plan, served.values, served.cell_mask)) == 2
    assert components(extract_mesh(plan, plain.values, plain.cell_mask)) == 1


def test_no_surface_raises_empty_surface() -> None:
    plan = GridPlan(origin=np.zeros(3), voxel=0.1, cells=(4, 4, 4), coarse_stride=1)
    blob = np.ones(plan.node_shape, np.float32)
    with pytest.raises(EmptySurfaceError):
        extract_mesh(plan, blob, None)  # all outside
    blob[2, 2, 2] = -1
    assert len(extract_mesh(plan, blob, None).faces) == 8
    with pytest.raises(EmptySurfaceError):
        extract_mesh(plan, blob, np.zeros(plan.node_shape, bool))  # surface outside the sampled cells
