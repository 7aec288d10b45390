"""A Triton Inference Server model repository for an exported graph (ONNX Runtime backend).

    DIR/ngif/config.pbtxt
    DIR/ngif/1/model.onnx

The config is generated from the graph's own inputs and outputs and checked by parsing it as
Triton's `ModelConfig` protobuf (message definitions from `tritonclient`).
"""

import shutil
from pathlib import Path

import onnx

from ngif_serve.engine.atomic import atomic_write_text

MODEL_NAME = "ngif"
_TYPES = {onnx.TensorProto.FLOAT: "TYPE_FP32", onnx.TensorProto.INT64: "TYPE_INT64"}


def _tensors(values) -> list[tuple[str, str, list[int]]]:
    out = []
    for v in values:
        t = v.type.tensor_type
        dims = [d.dim_value if d.HasField("dim_value") else -1 for d in t.shape.dim]
        out.append((v.name, _TYPES[t.elem_type], dims))
    return out


def graph_signature(path: Path) -> dict[str, list[tuple[str, str, list[int]]]]:
    """Inputs and outputs of an .onnx file as (name, Triton data type, dims with -1 for dynamic)."""
    graph = onnx.load(str(path), load_external_data=False).graph
    return {"input": _tensors(graph.input), "output": _tensors(graph.output)}


def config_text(signature: dict[str, list[tuple[str, str, list[int]]]], *, instances: int = 1) -> str:
    """config.pbtxt for the ONNX Runtime backend; the graph is unbatched (max_batch_size 0)."""
    lines = [f'name: "{MODEL_NAME}"', 'platform: "onnxruntime_onnx"', "max_batch_size: 0"]
    for kind in ("input", "output"):
        entries = [
            f'  {{ name: "{name}", data_type: {dtype}, dims: [ {", ".join(map(str, dims))} ] }}'
            for name, dtype, dims in signature[kind]
        ]
        lines += [f"{kind} [", ",\n".join(entries), "]"]
    lines += [f"instance_group [ {{ count: {instances}, kind: KIND_CPU }} ]"]
    return "\n".join(lines) + "\n"


def parse_config(text: str):
    """Parse config.pbtxt as Triton's ModelConfig message (raises on any unknown field or type)."""
    from google.protobuf import text_format
    from tritonclient.grpc import model_config_pb2

    return text_format.Parse(text, model_config_pb2.ModelConfig())


def write_repository(onnx_path: Path, root: Path) -> Path:
    """Write DIR/ngif/{config.pbtxt, 1/model.onnx}; returns the model directory."""
    text = config_text(graph_signature(onnx_path))
    parse_config(text)
    model_dir = root / MODEL_NAME
    (model_dir / "1").mkdir(parents=True, exist_ok=True)
    tmp = model_dir / "1" / ".model.onnx.tmp"
    shutil.copyfile(onnx_path, tmp)
    tmp.replace(model_dir / "1" / "model.onnx")
    atomic_write_text(model_dir / "config.pbtxt", text)
    return model_dir
