"""Trace a checkpoint into one standard-ONNX graph, with metadata, written atomically."""

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import onnx
import torch

from ngif_export.graph import ServingGraph
from ngif_export.metadata import graph_metadata, set_metadata, verification_metadata
from ngif_serve.engine.atomic import atomic_path, remove_stale_temporaries_of
from ngif_serve.engine.contract import INPUTS, dynamic_axes
from ngif_train.model.checkpoint import Checkpoint

DEFAULT_OPSET = 17
# The TorchScript-based exporter, pinned: dynamo=False traces this model into plain ONNX ops at
# opset 17, which every runtime (onnxruntime, Triton's ONNX backend, TensorRT) reads.
DYNAMO = False
TRACE_POINTS = 16  # trace with N ≥ 2 so no size-1 dimension is specialised


@dataclass(frozen=True)
class ExportResult:
    """What was written."""

    path: Path
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    opset: int
    size_bytes: int
    ops: tuple[str, ...]


def export_graph(
    checkpoint: Checkpoint,
    checkpoint_path: Path,
    out: Path,
    *,
    opset: int = DEFAULT_OPSET,
    normals: bool = True,
    check: Callable[[Path], None] | None = None,
) -> ExportResult:
    """Write the graph of `checkpoint` to `out` atomically: onnx.checker (full) and then `check`
    (called with the finished temporary file) must pass before the file takes its final name.
    Temporaries of `out` that a killed export left are removed first."""
    remove_stale_temporaries_of(out)
    graph = ServingGraph(checkpoint.model.float().eval(), normals=normals)
    betas = torch.tensor(checkpoint.info.betas, dtype=torch.float32)
    example = (torch.zeros(TRACE_POINTS, 3), torch.zeros(72), betas, torch.zeros(3))
    with atomic_path(out) as tmp, warnings.catch_warnings():
        # The tracer warns about constants it folds (the fallback normal); they are constants.
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        torch.onnx.export(
            graph,
            example,
            str(tmp),
            dynamo=DYNAMO,
            opset_version=opset,
            input_names=list(INPUTS),
            output_names=list(graph.output_names),
            dynamic_axes=dynamic_axes([*INPUTS, *graph.output_names]),
        )
        model = onnx.load(str(tmp))
        metadata = graph_metadata(checkpoint, checkpoint_path, graph.output_names)
        set_metadata(model, metadata | verification_metadata(model, checkpoint))
        onnx.checker.check_model(model, full_check=True)
        onnx.save(model, str(tmp))
        if check is not None:
            check(tmp)
    return ExportResult(
        path=out,
        inputs=tuple(INPUTS),
        outputs=graph.output_names,
        opset=opset,
        size_bytes=out.stat().st_size,
        ops=tuple(sorted({f"{n.domain or 'ai.onnx'}::{n.op_type}" for n in model.graph.node})),
    )
