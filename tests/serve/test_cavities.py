"""The served mesh has no interior cavities: closed inward shells go, floating specks and open
surfaces stay, and the rest of the mesh is untouched."""

from __future__ import annotations

import numpy as np

from ngif_serve.engine.cavities import face_components, fill_cavities
from ngif_serve.engine.grid import plan_grid
from ngif_serve.engine.meshing import Mesh, extract_mesh

PLAN = plan_grid(np.array([[-0.3, -0.3, -0.3], [0.3, 0.3, 0.3]]), 0.1, 64)


def ball(points: np.ndarray, centre: tuple[float, float, float], radius: float) -> np.ndarray:
    return np.linalg.norm(points - np.asarray(centre), axis=1) - radius


def mesh_of(sdf) -> Mesh:
    return extract_mesh(PLAN, PLAN.dense(lambda p: sdf(p).astype(np.float32)), None)


def volume(mesh: Mesh) -> float:
    v = mesh.vertices.astype(np.float64)[mesh.faces.astype(np.int64)]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


def test_a_pocket_inside_the_solid_is_filled_and_a_floating_speck_kept() -> None:
    def sdf(p: np.ndarray) -> np.ndarray:
        body = np.maximum(ball(p, (0, 0, 0), 0.25), -ball(p, (0.05, 0, 0), 0.08))  # a pocket inside
        return np.minimum(body, ball(p, (0, 0.33, 0), 0.03))  # a speck above it

    raw = mesh_of(sdf)
    assert int(face_components(raw.faces, len(raw.vertices)).max()) + 1 == 3
    filled = fill_cavities(raw, PLAN)
    assert int(face_components(filled.faces, len(filled.vertices)).max()) + 1 == 2  # the pocket went
    solid_and_speck = mesh_of(lambda p: np.minimum(ball(p, (0, 0, 0), 0.25), ball(p, (0, 0.33, 0), 0.03)))
    assert len(filled.faces) == len(solid_and_speck.faces)
    np.testing.assert_allclose(volume(filled), volume(solid_and_speck), rtol=1e-9)
    assert filled.faces.max() == len(filled.vertices) - 1  # no vertex left unused
    assert volume(filled) > volume(raw)  # the pocket's volume is solid now


def test_a_mesh_without_cavities_is_kept_as_it_is() -> None:
    whole = mesh_of(lambda p: ball(p, (0, 0, 0), 0.25))
    assert fill_cavities(whole, PLAN) is whole


def test_an_inward_surface_cut_open_by_the_grid_is_kept() -> None:
    # solid everywhere but in a ball beyond the grid's +x face: the ball's cap faces inwards, but it
    # reaches the boundary, so it may be the solid's outside; a speck floats in the free space
    mesh = mesh_of(lambda p: np.minimum(-ball(p, (0.6, 0, 0), 0.45), ball(p, (0.3, 0, 0), 0.04)))
    assert int(face_components(mesh.faces, len(mesh.vertices)).max()) + 1 == 2
    assert fill_cavities(mesh, PLAN) is mesh


def test_pockets_with_no_meshed_surface_around_them_are_kept() -> None:
    # the whole grid inside the solid: nothing meshed encloses the two pockets, so they are the surface
    pockets = mesh_of(lambda p: -np.minimum(ball(p, (-0.1, 0, 0), 0.07), ball(p, (0.1, 0, 0), 0.07)))
    assert int(face_components(pockets.faces, len(pockets.vertices)).max()) + 1 == 2
    assert volume(pockets) < 0
    assert fill_cavities(pockets, PLAN) is pockets
