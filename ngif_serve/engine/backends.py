"""Where a graph runs: onnxruntime on the CPU (``cpu``, the default), OpenVINO's CPU runtime
(``openvino``, the extra ``[openvino]``) or onnxruntime on an NVIDIA GPU (``cuda``, the extra
``[gpu]``: onnxruntime-gpu in place of onnxruntime). Each reads the same ONNX model from memory
and evaluates it in float32; every call may come from any thread, ``workers`` of them at once."""

from __future__ import annotations

import importlib.util
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
import onnx
import onnxruntime as ort

BACKENDS = ("cpu", "openvino", "cuda")
CUDA = "CUDAExecutionProvider"

Feeds = dict[str, np.ndarray]


class BackendError(Exception):
    """The backend cannot run here (its extra is not installed, no GPU, an unknown name)."""


class Graph:
    """A graph compiled for one backend: its input and output names and a thread-safe ``run``."""

    def __init__(self, inputs: set[str], outputs: list[str], run: Callable[[Feeds], list[Any]]) -> None:
        self.inputs = inputs
        self.outputs = outputs
        self._run = run

    def run(self, feeds: Feeds) -> dict[str, np.ndarray]:
        """The outputs, by name, for ``feeds`` (exactly ``inputs``)."""
        return dict(zip(self.outputs, self._run(feeds), strict=True))


def _session_options(threads: int) -> ort.SessionOptions:
    """Server-friendly onnxruntime options: ``threads`` intra-op threads, no spinning when idle."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    options.add_session_config_entry("session.inter_op.allow_spinning", "0")
    options.log_severity_level = 3
    return options


def _onnxruntime(model: onnx.ModelProto, provider: str, call_threads: int) -> Graph:
    session = ort.InferenceSession(
        model.SerializeToString(), _session_options(call_threads), providers=[provider]
    )
    if session.get_providers()[0] != provider:  # onnxruntime falls back to the CPU with a warning
        raise BackendError(f"onnxruntime could not start its {provider} (no usable device?)")
    outputs = [o.name for o in session.get_outputs()]
    return Graph({i.name for i in session.get_inputs()}, outputs, lambda feeds: session.run(outputs, feeds))


def _cuda(model: onnx.ModelProto) -> Graph:
    ort.preload_dlls()  # CUDA and cuDNN from the pip wheels of onnxruntime-gpu[cuda,cudnn], if there
    return _onnxruntime(model, CUDA, 1)


def _openvino(model: onnx.ModelProto, workers: int, call_threads: int) -> Graph:
    """One OpenVINO stream per worker (``call_threads`` cores each) and one infer request per
    calling thread (a request is not thread-safe); f32 throughout, as CPUs with AMX default to bf16."""
    import openvino as ov

    core = ov.Core()
    compiled = core.compile_model(
        core.read_model(model.SerializeToString(), b""),
        "CPU",
        {
            "NUM_STREAMS": workers,
            "INFERENCE_NUM_THREADS": workers * call_threads,
            "INFERENCE_PRECISION_HINT": "f32",
        },
    )
    local = threading.local()

    def run(feeds: Feeds) -> list[np.ndarray]:
        request = getattr(local, "request", None)
        if request is None:
            request = local.request = compiled.create_infer_request()
        results = request.infer(feeds)
        return [results[port] for port in compiled.outputs]

    inputs = {port.get_any_name() for port in compiled.inputs}
    declared = {o.name for o in model.graph.output}
    return Graph(inputs, [_declared_name(port, declared) for port in compiled.outputs], run)


def _declared_name(port: Any, declared: set[str]) -> str:
    """The graph's own name for an OpenVINO output port: OpenVINO merges tensors its CPU plugin
    makes one (a cast to float64, which it runs in float32, with its input), and a port then has
    several names, of which ``get_any_name`` may not be the one the graph declares."""
    names = sorted(set(port.get_names()) & declared)
    return names[0] if names else port.get_any_name()


def require(backend: str) -> None:
    """``BackendError`` where ``backend`` cannot run here: an unknown name, its extra not installed,
    an onnxruntime without the CUDA provider (a GPU that is not there shows only in ``open_graph``)."""
    if backend not in BACKENDS:
        raise BackendError(f"unknown backend {backend!r} (one of {', '.join(BACKENDS)})")
    if backend == "openvino" and importlib.util.find_spec("openvino") is None:
        raise BackendError(
            "backend openvino: the openvino runtime is not installed (pip install 'ngif[openvino]')"
        )
    if backend == "cuda" and CUDA not in ort.get_available_providers():
        raise BackendError(
            f"backend cuda: this onnxruntime ({ort.__version__}) has no CUDA provider; install the "
            "[gpu] extra (onnxruntime-gpu) in place of onnxruntime (docs/deploy.md)"
        )


def open_graph(model: onnx.ModelProto, backend: str, workers: int = 1, call_threads: int = 1) -> Graph:
    """``model`` compiled on ``backend`` for ``workers`` calls at once, each on ``call_threads``
    cores (the CPU backends; CUDA runs a call on the GPU). ``BackendError`` when it cannot run here."""
    require(backend)
    if backend == "openvino":
        return _openvino(model, workers, call_threads)
    if backend == "cuda":
        return _cuda(model)
    return _onnxruntime(model, "CPUExecutionProvider", call_threads)
