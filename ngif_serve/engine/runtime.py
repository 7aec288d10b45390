"""onnxruntime sessions for one model: SDF-only, normals-only (where the graph has normals) and
joints-only cuts of its graph.

Chunks of points run side by side on a pool of worker threads, each call on one core: the graph
is many small ops (24-joint features, 128-wide layers) that onnxruntime's intra-op threads split
poorly, so one call per core gives more points/s than one call on all cores (docs/benchmarks.md).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort

from ngif_serve.engine.graph_cut import prune_to_outputs
from ngif_serve.engine.model_file import ModelInfo, check_reference, read_model


@dataclass(frozen=True)
class Body:
    """Model conditioning: SMPL pose (72, axis-angle), betas (10), translation (3)."""

    pose: np.ndarray
    betas: np.ndarray
    transl: np.ndarray

    @classmethod
    def of(cls, pose: list[float], betas: list[float], transl: list[float]) -> Body:
        return cls(_float32(pose), _float32(betas), _float32(transl))


def _float32(values: list[float]) -> np.ndarray:
    return np.asarray(values, dtype=np.float32).reshape(-1)


def session_options(threads: int) -> ort.SessionOptions:
    """Server-friendly options: ``threads`` intra-op threads, no spinning when idle."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    options.add_session_config_entry("session.inter_op.allow_spinning", "0")
    options.log_severity_level = 3
    return options


class GraphSession:
    """One graph; feeds only the inputs the graph still has."""

    def __init__(self, model: onnx.ModelProto, options: ort.SessionOptions) -> None:
        self.session = ort.InferenceSession(
            model.SerializeToString(), options, providers=["CPUExecutionProvider"]
        )
        self.inputs = {i.name for i in self.session.get_inputs()}
        self.outputs = [o.name for o in self.session.get_outputs()]

    def run(self, body: Body, points: np.ndarray) -> dict[str, np.ndarray]:
        feed = {"points": points, "pose": body.pose, "betas": body.betas, "transl": body.transl}
        results = self.session.run(self.outputs, {k: v for k, v in feed.items() if k in self.inputs})
        return dict(zip(self.outputs, results, strict=True))


MIN_SPLIT = 512  # points: smaller chunks cost more in the hand-over to a worker than they save


QueryCounter = Callable[[str, int], None]  # (graph: "sdf" or "normals", points evaluated)


def _uncounted(graph: str, points: int) -> None:
    """The default ``count`` of ``ModelRuntime``."""


def _unbounded() -> None:
    """A ``check`` that never stops the work."""


class ModelRuntime:
    """Chunked evaluation of an ngif model on ``threads`` cores; ``check`` runs before each chunk
    (deadlines, clients gone) and ``count`` after it. One runtime may serve several requests at once:
    their chunks share the pool."""

    def __init__(
        self,
        model: onnx.ModelProto,
        info: ModelInfo,
        threads: int,
        chunk_points: int,
        count: QueryCounter = _uncounted,
    ) -> None:
        options = session_options(1)
        self.info = info
        self.count = count
        self.threads = threads
        self.chunk_points = chunk_points
        self.pool = ThreadPoolExecutor(threads, thread_name_prefix="ngif-onnx")
        self.normals_graph = (
            GraphSession(prune_to_outputs(model, ["normals"]), options) if info.network_normals else None
        )
        self.sdf_graph = GraphSession(prune_to_outputs(model, ["sdf"]), options)
        self.joints_graph = GraphSession(prune_to_outputs(model, ["joints"]), options)

    def joints(self, body: Body) -> np.ndarray:
        """Posed joints [24,3] (world metres)."""
        return self.joints_graph.run(body, np.zeros((1, 3), np.float32))["joints"]

    def _chunked(
        self, session: GraphSession, name: str, body: Body, points: np.ndarray, check: Callable[[], None]
    ) -> np.ndarray:
        """Run ``session`` on non-empty ``points`` in chunks (one per thread at least, of
        ``MIN_SPLIT`` points at least) and return output ``name``; the first failing chunk's error
        is raised and the chunks not yet begun are cancelled. One chunk runs on the caller's thread."""
        size = min(self.chunk_points, max(-(-len(points) // self.threads), MIN_SPLIT))

        def run(start: int) -> np.ndarray:
            check()
            chunk = np.ascontiguousarray(points[start : start + size])
            out = session.run(body, chunk)[name]
            self.count(name, len(chunk))
            return out

        if size >= len(points):
            return run(0)
        return np.concatenate(list(self.pool.map(run, range(0, len(points), size))))

    def sdf(self, body: Body, points: np.ndarray, check: Callable[[], None]) -> np.ndarray:
        """Signed distance [M] at world points [M,3], from the SDF-only graph."""
        return self._chunked(self.sdf_graph, "sdf", body, points, check)

    def normals(self, body: Body, points: np.ndarray, check: Callable[[], None]) -> np.ndarray:
        """Network normals [M,3] at world points (the graph without the SDF-only part); only for a
        model with ``info.network_normals``."""
        if self.normals_graph is None:
            raise ValueError(f"{self.info.path}: the graph has no normals output")
        return self._chunked(self.normals_graph, "normals", body, points, check)

    def outputs(self, feeds: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """SDF (and network normals, where the graph has them) at ``feeds["points"]`` for the body in
        ``feeds`` (the graph's input names)."""
        body = Body(feeds["pose"], feeds["betas"], feeds["transl"])
        points = feeds["points"]
        out = {"sdf": self.sdf(body, points, _unbounded)}
        if self.info.network_normals:
            out["normals"] = self.normals(body, points, _unbounded)
        return out


def load_runtime(
    path: Path, threads: int, chunk_points: int, count: QueryCounter = _uncounted
) -> ModelRuntime:
    """The runtime of the model file at ``path``, its reference outputs checked (``ModelError``)."""
    model, info = read_model(path)
    runtime = ModelRuntime(model, info, threads, chunk_points, count)
    check_reference(info, runtime.outputs)
    return runtime
