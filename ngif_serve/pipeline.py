"""One animation: pose → joints → tight grid → narrow-band SDF → marching cubes → normals → GLB."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ngif_serve.extraction import sample_sdf
from ngif_serve.glb import encode_glb
from ngif_serve.grid import plan_grid
from ngif_serve.meshing import Mesh, extract_mesh, face_normals, unit_normals
from ngif_serve.runtime import Body, ModelRuntime
from ngif_serve.timing import Deadline, StageTimer

NormalsMode = Literal["network", "mesh"]


@dataclass(frozen=True)
class Animation:
    """The encoded mesh and what it cost."""

    glb: bytes
    mesh: Mesh
    grid_queries: int
    normal_queries: int
    dense_queries: int


def animate(
    runtime: ModelRuntime,
    body: Body,
    resolution: int,
    normals: NormalsMode,
    deadline: Deadline,
    timer: StageTimer,
    lipschitz: float,
    fine_lipschitz: float,
) -> Animation:
    """Run the whole pipeline; raises ``EmptySurfaceError`` or ``DeadlineExceededError``."""
    with timer.stage("joints"):
        joints = runtime.joints(body)
    plan = plan_grid(joints, runtime.info.bounds_margin, resolution)

    def sdf(points: np.ndarray) -> np.ndarray:
        start = time.perf_counter()
        try:
            return runtime.sdf(body, points, deadline.check)
        finally:
            timer.add("grid_net", time.perf_counter() - start)

    with timer.stage("grid"):
        field = sample_sdf(plan, sdf, lipschitz, fine_lipschitz)
    deadline.check()
    with timer.stage("mc"):
        mesh = extract_mesh(plan, field.values, field.cell_mask)
    deadline.check()
    with timer.stage("normals"):
        fallback = face_normals(mesh)
        raw = runtime.normals(body, mesh.vertices, deadline.check) if normals == "network" else fallback
        unit = unit_normals(raw, fallback)
    with timer.stage("glb"):
        extras = {"ngif.version": runtime.info.version, "resolution": resolution, "normals": normals}
        glb = encode_glb(mesh.vertices, unit, mesh.faces, extras)
    return Animation(
        glb=glb,
        mesh=mesh,
        grid_queries=field.queries,
        normal_queries=len(mesh.vertices) if normals == "network" else 0,
        dense_queries=plan.node_count,
    )
