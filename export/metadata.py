"""The `metadata_props` of an exported graph: everything the server needs beside the graph itself."""

import hashlib
from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort

from ngif_serve.engine.contract import contract_metadata
from ngif_serve.engine.integrity import integrity_metadata
from ngif_train import __version__
from ngif_train.body.smpl_tree import JOINT_NAMES
from ngif_train.model.checkpoint import Checkpoint


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def graph_metadata(checkpoint: Checkpoint, checkpoint_path: Path, outputs: tuple[str, ...]) -> dict[str, str]:
    """The metadata of a graph exported from `checkpoint` (all values are strings, JSON where structured)."""
    info = checkpoint.info
    return contract_metadata(
        version=__version__,
        config=checkpoint.config,
        checkpoint_sha256=file_sha256(checkpoint_path),
        joint_names=JOINT_NAMES,
        bounds_margin=info.bounds_margin,
        default_betas=info.betas,
        betas_range=info.betas_range,
        outputs=outputs,
        provenance=info.provenance,
    )


def verification_metadata(model: onnx.ModelProto, checkpoint: Checkpoint) -> dict[str, str]:
    """The graph's digest and its outputs (onnxruntime) at the reference inputs, for the server to
    check at load (keys and inputs: `ngif_serve.engine.integrity`)."""
    session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    names = [o.name for o in session.get_outputs()]

    def run(feeds: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return dict(zip(names, session.run(names, feeds), strict=True))

    return integrity_metadata(model, run, checkpoint.info.betas)


def set_metadata(model: onnx.ModelProto, metadata: dict[str, str]) -> None:
    """Replace the model's metadata_props with `metadata`."""
    del model.metadata_props[:]
    for key, value in metadata.items():
        model.metadata_props.add(key=key, value=value)
