"""Backends (``--device``): OpenVINO gives the bundled graphs' SDF and normals within the export parity
bounds of onnxruntime's and the same surface (vertex for vertex, except where a grid corner within
their difference of zero takes the other sign); a backend whose outputs stray past those bounds at the
reference inputs is refused at load; one that cannot run here (CUDA without onnxruntime-gpu, an
extra not installed) is one line, and the CLIs exit 2."""

from __future__ import annotations

import math
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest
import trimesh
from bundled import EXPORTS
from fake_model import POSES
from scipy.spatial import cKDTree
from serve_helpers import REPO
from test_animate_cli import ngif_animate

from ngif_serve.engine import backends, runtime
from ngif_serve.engine.backends import CUDA, BackendError, Graph, open_graph, require
from ngif_serve.engine.integrity import ANGLE_TOLERANCE_DEG, SDF_TOLERANCE, angle_deg
from ngif_serve.engine.model_file import ModelError, read_model
from ngif_serve.engine.pipeline import Meshing
from ngif_serve.engine.runtime import Body, ModelRuntime, load_runtime
from ngif_serve.engine.timing import Deadline, StageTimer

BUNDLED = EXPORTS
VERTEX_TOLERANCE = 1e-4  # metres: marching cubes on fields within SDF_TOLERANCE of each other
RETRIANGULATED = 1e-3  # share of the vertices that a sign flip at a near-zero corner may move
OFF_SURFACE = 1e-3  # metres: how far such a vertex may lie from the other mesh (a cell is ~15 mm)
WALK = Body.of(POSES["walk"], [0.0] * 10, [0.0] * 3)
no_cuda = pytest.mark.skipif(CUDA in ort.get_available_providers(), reason="onnxruntime-gpu is installed")


@cache
def _runtime(garment: str, backend: str) -> ModelRuntime:
    return load_runtime(BUNDLED[garment], 2, 4096, backend=backend)  # reference outputs checked there


def _near_body(garment: str, count: int = 20_000) -> np.ndarray:
    """Points in the walk's joint box grown by 10 cm: the body, its clothes and the air around."""
    joints = _runtime(garment, "cpu").joints(WALK)
    rng = np.random.default_rng(0)
    return rng.uniform(joints.min(0) - 0.1, joints.max(0) + 0.1, (count, 3)).astype(np.float32)


@pytest.mark.parametrize("garment", sorted(BUNDLED))
def test_openvino_sdf_and_normals_within_the_parity_bounds(garment: str) -> None:
    pytest.importorskip("openvino")
    points = _near_body(garment)
    cpu, ov = _runtime(garment, "cpu"), _runtime(garment, "openvino")
    sdf_error = np.abs(ov.sdf(WALK, points, lambda: None) - cpu.sdf(WALK, points, lambda: None)).max()
    angle = angle_deg(ov.normals(WALK, points, lambda: None), cpu.normals(WALK, points, lambda: None)).max()
    assert sdf_error <= SDF_TOLERANCE and angle <= ANGLE_TOLERANCE_DEG, (sdf_error, angle)
    np.testing.assert_allclose(ov.joints(WALK), cpu.joints(WALK), atol=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("garment", sorted(BUNDLED))
def test_openvino_meshes_the_same_surface(garment: str) -> None:
    pytest.importorskip("openvino")
    meshes = [
        Meshing(128).surface(_runtime(garment, b), WALK, "network", Deadline(math.inf), StageTimer())[0]
        for b in ("cpu", "openvino")
    ]
    (cpu, cpu_normals), (ov, ov_normals) = ((s.mesh, s.normals) for s in meshes)
    to_cpu, nearest = cKDTree(cpu.vertices).query(ov.vertices)
    to_ov = cKDTree(ov.vertices).query(cpu.vertices)[0]
    matched = to_cpu <= VERTEX_TOLERANCE
    assert angle_deg(ov_normals[matched], cpu_normals[nearest[matched]]).max() <= ANGLE_TOLERANCE_DEG
    # A grid corner whose SDF lies within the backends' difference of zero may take the other sign,
    # which re-triangulates the cells around it: so few vertices, all on the other mesh's surface.
    for a, b, distance in ((ov, cpu, to_cpu), (cpu, ov, to_ov)):
        moved = a.vertices[distance > VERTEX_TOLERANCE]
        assert len(moved) <= RETRIANGULATED * len(a.vertices), (
            f"{len(moved)} of {len(a.vertices)} vertices moved"
        )
        if len(moved):
            off = trimesh.Trimesh(b.vertices, b.faces, process=False).nearest.on_surface(moved)[1]
            assert off.max() <= OFF_SURFACE, f"a vertex {off.max() * 1000:.2f} mm off the other mesh"


def _skewed(sdf_offset: float, turn_deg: float):
    """``open_graph`` with outputs off onnxruntime's: SDF shifted, normals turned about z."""
    c, s = math.cos(math.radians(turn_deg)), math.sin(math.radians(turn_deg))
    turn = np.asarray([[c, -s, 0], [s, c, 0], [0, 0, 1]], np.float32)

    def skew(name: str, value: np.ndarray) -> np.ndarray:
        if name == "sdf":
            return value + np.float32(sdf_offset)
        return value @ turn.T if name == "normals" else value

    def opened(model, backend, workers=1, call_threads=1) -> Graph:
        graph = open_graph(model, backend, workers, call_threads)
        run = lambda feeds: [skew(n, v) for n, v in graph.run(feeds).items()]  # noqa: E731
        return Graph(graph.inputs, graph.outputs, run)

    return opened


@pytest.mark.parametrize(
    ("sdf_offset", "turn_deg", "refused"),
    [(0.5 * SDF_TOLERANCE, 0.5 * ANGLE_TOLERANCE_DEG, None), (2 * SDF_TOLERANCE, 0.0, "max |Δsdf|"),
     (0.0, 2 * ANGLE_TOLERANCE_DEG, "max normals angle")],
)  # fmt: skip
def test_a_backend_past_the_parity_bounds_is_refused(
    sdf_offset: float, turn_deg: float, refused: str | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(runtime, "open_graph", _skewed(sdf_offset, turn_deg))
    if refused is None:
        load_runtime(BUNDLED["tight"], 1, 4096)
        return
    with pytest.raises(ModelError, match="outputs at the reference inputs differ") as caught:
        load_runtime(BUNDLED["tight"], 1, 4096)
    message = str(caught.value)
    assert refused in message and message.endswith("(backend cpu)") and len(message.splitlines()) == 1


@no_cuda
def test_cuda_without_onnxruntime_gpu_is_one_line(fake_model: Path) -> None:
    model, _ = read_model(fake_model)
    with pytest.raises(BackendError, match=r"backend cuda: .* no CUDA provider; install the \[gpu\] extra"):
        open_graph(model, "cuda")


def test_a_missing_extra_or_unknown_backend_is_one_line(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(BackendError, match="unknown backend 'tpu'"):
        require("tpu")
    monkeypatch.setattr(backends.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(BackendError, match=r"openvino runtime is not installed .*ngif\[openvino\]"):
        require("openvino")


@no_cuda
def test_serve_and_animate_with_cuda_here_are_one_line_and_exit_2(fake_model: Path, tmp_path: Path) -> None:
    serve = [sys.executable, "-m", "ngif_serve", "--model", str(fake_model), "--device", "cuda"]
    motion = tmp_path / "still.json"
    motion.write_text('{"fps": 30, "poses": [[' + ", ".join(["0"] * 72) + "]]}")
    runs = {
        "ngif-serve": subprocess.run(serve, cwd=REPO, capture_output=True, text=True, timeout=60),
        "ngif-animate": ngif_animate(motion, tmp_path / "o.glb", "--model", fake_model, "--device", "cuda"),
    }
    for prog, run in runs.items():
        lines = run.stderr.strip().splitlines()
        assert run.returncode == 2 and len(lines) == 1, run.stderr
        assert lines[0].startswith(f"{prog}: error: backend cuda: ") and "onnxruntime-gpu" in lines[0]
