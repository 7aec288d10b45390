"""Sessions for one model on one backend (``ngif_serve.engine.backends``): SDF-only, normals-only
(where the graph has normals) and joints-only cuts of its graph.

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

from ngif_serve.engine.backends import open_graph
from ngif_serve.engine.graph_cut import prune_to_outputs, split_per_point
from ngif_serve.engine.model_file import ModelError, ModelInfo, check_reference, read_model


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


class GraphSession:
    """One graph on ``backend`` (``open_graph``'s arguments), split at load into its pose stage and
    its point stage (``split_per_point``; a graph without points, e.g. the joints, is not split):
    ``bind`` runs the pose stage once for a body, ``run_bound`` the point stage for each chunk of
    points; each feeds only the inputs its graph has."""

    def __init__(
        self, model: onnx.ModelProto, backend: str = "cpu", workers: int = 1, call_threads: int = 1
    ) -> None:
        pose, point = (None, model)
        if "points" in {i.name for i in model.graph.input}:
            pose, point = split_per_point(model)
        has_pose_stage = pose is not None and len(pose.graph.output) > 0
        self.pose_graph = open_graph(pose, backend, 1, call_threads) if has_pose_stage else None
        self.graph = open_graph(point, backend, workers, call_threads)

    def bind(self, body: Body) -> dict[str, np.ndarray]:
        """The point stage's inputs for ``body``: its own and the pose stage's outputs."""
        feed = {"pose": body.pose, "betas": body.betas, "transl": body.transl}
        if self.pose_graph is not None:
            feed |= self.pose_graph.run({k: v for k, v in feed.items() if k in self.pose_graph.inputs})
        return {k: v for k, v in feed.items() if k in self.graph.inputs}

    def run_bound(self, bound: dict[str, np.ndarray], points: np.ndarray) -> dict[str, np.ndarray]:
        """The outputs at ``points`` for the body ``bound`` came from."""
        return self.graph.run({**bound, "points": points} if "points" in self.graph.inputs else bound)

    def run(self, body: Body, points: np.ndarray) -> dict[str, np.ndarray]:
        return self.run_bound(self.bind(body), points)


MIN_SPLIT = 512  # points: smaller chunks cost more in the hand-over to a worker than they save


QueryCounter = Callable[[str, int], None]  # (graph: "sdf" or "normals", points evaluated)


def _uncounted(graph: str, points: int) -> None:
    """The default ``count`` of ``ModelRuntime``."""


def _unbounded() -> None:
    """A ``check`` that never stops the work."""


class ModelRuntime:
    """Chunked evaluation of an ngif model on ``backend`` (``BACKENDS``), ``threads`` chunks side by
    side; ``check`` runs before each chunk (deadlines, clients gone) and ``count`` after it. One
    runtime may serve several requests at once: their chunks share the pool."""

    def __init__(
        self,
        model: onnx.ModelProto,
        info: ModelInfo,
        threads: int,
        chunk_points: int,
        count: QueryCounter = _uncounted,
        backend: str = "cpu",
    ) -> None:
        self.info = info
        self.count = count
        self.threads = threads
        self.chunk_points = chunk_points
        self.pool = ThreadPoolExecutor(threads, thread_name_prefix="ngif-onnx")
        self.backend = backend

        def session(output: str) -> GraphSession:
            return GraphSession(prune_to_outputs(model, [output]), backend, threads)

        self.normals_graph = session("normals") if info.network_normals else None
        self.sdf_graph = session("sdf")
        self.joints_graph = session("joints")

    def joints(self, body: Body) -> np.ndarray:
        """Posed joints [24,3] (world metres)."""
        return self.joints_graph.run(body, np.zeros((1, 3), np.float32))["joints"]

    def bind(self, body: Body) -> BoundBody:
        """``body`` with its pose stages run once, for any number of point sets (one request)."""
        return BoundBody(self, body)

    def chunked(
        self,
        session: GraphSession,
        name: str,
        inputs: dict[str, np.ndarray],
        points: np.ndarray,
        check: Callable[[], None],
    ) -> np.ndarray:
        """Run ``session``'s point stage (``inputs`` from its ``bind``) on non-empty
        ``points`` in chunks and return output ``name``; the first failing chunk's error is raised
        and the chunks not yet begun are cancelled. The chunks are as many as whole rounds of one
        per thread at most ``chunk_points`` long need, of equal length (``MIN_SPLIT`` at least), so
        no round runs one short chunk alone; one chunk runs on the caller's thread."""
        rounds = max(-(-len(points) // (self.threads * self.chunk_points)), 1)
        size = max(-(-len(points) // (rounds * self.threads)), MIN_SPLIT)

        def run(start: int) -> np.ndarray:
            check()
            chunk = np.ascontiguousarray(points[start : start + size])
            out = session.run_bound(inputs, chunk)[name]
            self.count(name, len(chunk))
            return out

        if size >= len(points):
            return run(0)
        return np.concatenate(list(self.pool.map(run, range(0, len(points), size))))

    def sdf(self, body: Body, points: np.ndarray, check: Callable[[], None]) -> np.ndarray:
        """Signed distance [M] at world points [M,3], from the SDF-only graph."""
        return self.bind(body).sdf(points, check)

    def normals(self, body: Body, points: np.ndarray, check: Callable[[], None]) -> np.ndarray:
        """Network normals [M,3] at world points (the graph without the SDF-only part); only for a
        model with ``info.network_normals``."""
        return self.bind(body).normals(points, check)

    def outputs(self, feeds: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """SDF (and network normals, where the graph has them) at ``feeds["points"]`` for the body in
        ``feeds`` (the graph's input names)."""
        body = Body(feeds["pose"], feeds["betas"], feeds["transl"])
        points = feeds["points"]
        out = {"sdf": self.sdf(body, points, _unbounded)}
        if self.info.network_normals:
            out["normals"] = self.normals(body, points, _unbounded)
        return out


class BoundBody:
    """One body on a ``ModelRuntime``: each graph's pose stage runs once, at its first use (for the
    multi-shape model's pose burial, a 2048² product: ≈ 11 ms), not once per point set."""

    def __init__(self, runtime: ModelRuntime, body: Body) -> None:
        self.runtime = runtime
        self.body = body
        self._inputs: dict[str, dict[str, np.ndarray]] = {}

    def _run(
        self, name: str, session: GraphSession, points: np.ndarray, check: Callable[[], None]
    ) -> np.ndarray:
        if name not in self._inputs:
            self._inputs[name] = session.bind(self.body)
        return self.runtime.chunked(session, name, self._inputs[name], points, check)

    def sdf(self, points: np.ndarray, check: Callable[[], None]) -> np.ndarray:
        """Signed distance [M] at world points [M,3] (``ModelRuntime.sdf``)."""
        return self._run("sdf", self.runtime.sdf_graph, points, check)

    def normals(self, points: np.ndarray, check: Callable[[], None]) -> np.ndarray:
        """Network normals [M,3] at world points (``ModelRuntime.normals``)."""
        if self.runtime.normals_graph is None:
            raise ValueError(f"{self.runtime.info.path}: the graph has no normals output")
        return self._run("normals", self.runtime.normals_graph, points, check)


def load_runtime(
    path: Path, threads: int, chunk_points: int, count: QueryCounter = _uncounted, backend: str = "cpu"
) -> ModelRuntime:
    """The runtime of the model file at ``path`` on ``backend``, its reference outputs checked there
    (``ModelError``: a changed graph, or a backend off the export parity bounds; ``BackendError``:
    the backend cannot run here)."""
    model, info = read_model(path)
    runtime = ModelRuntime(model, info, threads, chunk_points, count, backend)
    try:
        check_reference(info, runtime.outputs)
    except ModelError as exc:
        raise ModelError(f"{exc} (backend {backend})") from None
    return runtime
