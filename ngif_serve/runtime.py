"""onnxruntime sessions for one model: SDF-only, normals-only and joints-only cuts of its graph."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import onnx
import onnxruntime as ort

from ngif_serve.graph_cut import prune_to_outputs
from ngif_serve.model_file import ModelInfo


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
    """Server-friendly options: fixed intra-op threads, no spinning when idle."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    options.add_session_config_entry("session.inter_op.allow_spinning", "0")
    options.log_severity_level = 3
    return options


class _Session:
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


class ModelRuntime:
    """Chunked evaluation of an ngif model; ``check`` is called between chunks (deadlines)."""

    def __init__(self, model: onnx.ModelProto, info: ModelInfo, threads: int, chunk_points: int) -> None:
        options = session_options(threads)
        self.info = info
        self.chunk_points = chunk_points
        self.normals_graph = _Session(prune_to_outputs(model, ["normals"]), options)
        self.sdf_graph = _Session(prune_to_outputs(model, ["sdf"]), options)
        self.joints_graph = _Session(prune_to_outputs(model, ["joints"]), options)

    def joints(self, body: Body) -> np.ndarray:
        """Posed joints [24,3] (world metres)."""
        return self.joints_graph.run(body, np.zeros((1, 3), np.float32))["joints"]

    def _chunked(
        self, session: _Session, name: str, body: Body, points: np.ndarray, check: Callable[[], None]
    ) -> np.ndarray:
        """Run ``session`` on non-empty ``points`` in chunks and return output ``name``."""
        parts = []
        for start in range(0, len(points), self.chunk_points):
            check()
            parts.append(
                session.run(body, np.ascontiguousarray(points[start : start + self.chunk_points]))[name]
            )
        return np.concatenate(parts)

    def sdf(self, body: Body, points: np.ndarray, check: Callable[[], None]) -> np.ndarray:
        """Signed distance [M] at world points [M,3], from the SDF-only graph."""
        return self._chunked(self.sdf_graph, "sdf", body, points, check)

    def normals(self, body: Body, points: np.ndarray, check: Callable[[], None]) -> np.ndarray:
        """Network normals [M,3] at world points (the graph without the SDF-only part)."""
        return self._chunked(self.normals_graph, "normals", body, points, check)
