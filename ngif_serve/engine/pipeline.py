"""One animation: pose → joints → tight grid → narrow-band SDF → marching cubes → cavities filled →
normals → GLB.

``extract`` (grid → mesh → unit normals) is the one mesher: the server's ``animate`` and
``ngif-eval`` (``ngif_train.evaluation.reconstruct``, with torch callables) both call it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ngif_serve.engine.cavities import fill_cavities
from ngif_serve.engine.extraction import BAND_LIPSCHITZ, FINE_BAND_LIPSCHITZ, SdfFn, sample_sdf
from ngif_serve.engine.glb import encode_glb
from ngif_serve.engine.grid import GridPlan, plan_grid
from ngif_serve.engine.meshing import (
    Mesh,
    MeshTooLargeError,
    extract_mesh,
    mesh_vertex_normals,
    unit_normals,
    unusable_rows,
)
from ngif_serve.engine.runtime import Body, ModelRuntime
from ngif_serve.engine.timing import Deadline, StageTimer

NormalsMode = Literal["network", "mesh"]
NormalsFn = Callable[[np.ndarray], np.ndarray]  # float32 [V,3] vertices → [V,3] normals (any length)


@dataclass(frozen=True)
class Surface:
    """A mesh with unit vertex normals, and the SDF queries its grid took."""

    mesh: Mesh
    normals: np.ndarray  # float32 [V,3]
    grid_queries: int


def _no_check() -> None:
    """The default ``check`` of ``extract``: no deadline."""


def extract(
    plan: GridPlan,
    sdf: SdfFn,
    normals: NormalsFn | None,
    lipschitz: float,
    fine_lipschitz: float,
    timer: StageTimer | None = None,
    check: Callable[[], None] = _no_check,
    max_faces: int | None = None,
) -> Surface:
    """Narrow-band sampling of ``sdf`` on ``plan``, marching cubes, interior cavities filled
    (``fill_cavities``), then unit normals: ``normals`` at the vertices (``None``: the mesh's own
    vertex normals), unusable rows replaced by the mesh's.
    ``timer`` gets stages grid, mc and normals; ``check`` runs between them. Raises ``EmptySurfaceError``, and
    ``MeshTooLargeError`` past ``max_faces`` (before any normal is computed)."""
    timer = StageTimer() if timer is None else timer
    with timer.stage("grid"):
        field = sample_sdf(plan, sdf, lipschitz, fine_lipschitz)
    check()
    with timer.stage("mc"):
        mesh = fill_cavities(extract_mesh(plan, field.values, field.cell_mask), plan)
    if max_faces is not None and len(mesh.faces) > max_faces:
        raise MeshTooLargeError(f"{len(mesh.faces)} faces, over this server's cap of {max_faces}")
    check()
    with timer.stage("normals"):
        raw = mesh_vertex_normals(mesh) if normals is None else normals(mesh.vertices)
        # the mesh's own normals only where some network normal is unusable (rare)
        fallback = mesh_vertex_normals(mesh) if normals is not None and unusable_rows(raw).any() else raw
        unit = unit_normals(raw, fallback)
    return Surface(mesh, unit, field.queries)


@dataclass(frozen=True)
class Animation:
    """The encoded mesh, the normals it carries, and what it cost."""

    glb: bytes
    mesh: Mesh
    normals: NormalsMode
    grid_queries: int
    normal_queries: int
    dense_queries: int


@dataclass(frozen=True)
class Meshing:
    """How a body is meshed: grid resolution, the narrow band's gradient bounds, the face cap."""

    resolution: int
    lipschitz: float = BAND_LIPSCHITZ
    fine_lipschitz: float = FINE_BAND_LIPSCHITZ
    max_faces: int | None = None

    def surface(
        self, runtime: ModelRuntime, body: Body, normals: NormalsMode, deadline: Deadline, timer: StageTimer
    ) -> tuple[Surface, GridPlan]:
        """The surface of ``body`` and the grid it was meshed on; raises ``EmptySurfaceError``,
        ``MeshTooLargeError`` (past ``max_faces``), ``DeadlineExceededError`` or ``ClientGoneError``."""
        with timer.stage("joints"):
            joints = runtime.joints(body)
        plan = plan_grid(joints, runtime.info.bounds_margin, self.resolution)
        bound = runtime.bind(body)

        def sdf(points: np.ndarray) -> np.ndarray:
            start = time.perf_counter()
            try:
                return bound.sdf(points, deadline.check)
            finally:
                timer.add("grid_net", time.perf_counter() - start)

        def network(vertices: np.ndarray) -> np.ndarray:
            return bound.normals(vertices, deadline.check)

        surface = extract(
            plan,
            sdf,
            network if normals == "network" and runtime.info.network_normals else None,
            self.lipschitz,
            self.fine_lipschitz,
            timer,
            deadline.check,
            self.max_faces,
        )
        return surface, plan


def animate(
    runtime: ModelRuntime,
    body: Body,
    resolution: int,
    normals: NormalsMode,
    deadline: Deadline,
    timer: StageTimer,
    lipschitz: float,
    fine_lipschitz: float,
    max_faces: int | None = None,
) -> Animation:
    """Run the whole pipeline (``Meshing.surface``, then GLB), with mesh normals where the model
    has no normals output, and its errors."""
    if not runtime.info.network_normals:
        normals = "mesh"
    meshing = Meshing(resolution, lipschitz, fine_lipschitz, max_faces)
    surface, plan = meshing.surface(runtime, body, normals, deadline, timer)
    with timer.stage("glb"):
        extras = {"ngif.version": runtime.info.version, "resolution": resolution, "normals": normals}
        glb = encode_glb(surface.mesh.vertices, surface.normals, surface.mesh.faces, extras)
    return Animation(
        glb=glb,
        mesh=surface.mesh,
        normals=normals,
        grid_queries=surface.grid_queries,
        normal_queries=len(surface.mesh.vertices) if normals == "network" else 0,
        dense_queries=plan.node_count,
    )
