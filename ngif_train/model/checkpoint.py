"""Checkpoints: one file that holds everything later stages need (docs/model.md).

    format, version          "ngif-checkpoint", 2 (2: the skinning prior and the chain pose conditioning)
    config                   the full run config (its "model" part builds the networks)
    state_dict               network weights (and the skeleton buffers)
    skeleton                 parents, rest_joints (24, 3), joint_dirs (24, 3, 10)
    info                     subject betas (a multi-shape model: the training shapes' mean, and
                             their per-component range), bounds margin, provenance
    training (optional)      step, optimizer and RNG states: what `--resume` needs

Saved with `torch.save` as plain containers and tensors, read back with `weights_only=True`
(no pickled code), written atomically.
"""

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ngif_serve.engine.atomic import atomic_write_bytes
from ngif_train.body.skeleton import SkeletonData
from ngif_train.errors import NgifError
from ngif_train.model.config import ConfigError, ModelConfig, from_dict
from ngif_train.model.neural_gif import NeuralGIF

FORMAT = "ngif-checkpoint"
VERSION = 2


class CheckpointError(NgifError, ValueError):
    """A missing, unreadable or foreign checkpoint; its message is one line naming the file."""


@dataclass(frozen=True)
class CheckpointInfo:
    """What a trained model knows about its subject and where its surface lies.

    The surface of any pose lies inside the bounding box of the posed joints grown by
    `bounds_margin` metres on every side. `betas_range` is the per-component (min, max) of the
    betas the model was trained on; left empty, the subject's betas (a single-shape model).
    """

    betas: tuple[float, ...]
    bounds_margin: float
    provenance: dict[str, Any] = field(default_factory=dict)
    betas_range: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        if not self.betas_range:
            object.__setattr__(self, "betas_range", tuple((b, b) for b in self.betas))

    @property
    def multi_shape(self) -> bool:
        """Whether the model was trained on more than one body shape."""
        return any(lo != hi for lo, hi in self.betas_range)

    def posed_box(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) corners of the box that holds the surface for posed joints (24, 3)."""
        return joints.min(0) - self.bounds_margin, joints.max(0) + self.bounds_margin


@dataclass
class Checkpoint:
    """A loaded checkpoint: the model (eval mode), its config, info and any training state."""

    model: NeuralGIF
    config: dict[str, Any]
    info: CheckpointInfo
    training: dict[str, Any] | None


def save_checkpoint(
    path: str | Path,
    model: NeuralGIF,
    config: dict[str, Any],
    info: CheckpointInfo,
    training: dict[str, Any] | None = None,
) -> None:
    """Write a checkpoint atomically (a kill leaves the previous file intact)."""
    skeleton = model.skeleton
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "config": config,
        "state_dict": model.state_dict(),
        "skeleton": {
            "parents": list(skeleton.parents),
            "rest_joints": skeleton.rest_joints.detach().clone(),
            "joint_dirs": skeleton.joint_dirs.detach().clone(),
        },
        "info": {
            "betas": list(info.betas),
            "bounds_margin": info.bounds_margin,
            "provenance": info.provenance,
        }
        | ({"betas_range": [list(r) for r in info.betas_range]} if info.multi_shape else {}),
        "training": training,
    }
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def load_checkpoint(path: str | Path) -> Checkpoint:
    """Read and rebuild a checkpoint; CheckpointError (one line) for any bad file."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated zip, foreign pickle, …: torch raises many types
        raise CheckpointError(f"{path}: not a readable checkpoint ({type(exc).__name__})") from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not an ngif checkpoint")
    if payload.get("version") != VERSION:
        raise CheckpointError(
            f"{path}: checkpoint version {payload.get('version')} (this ngif reads {VERSION})"
        )
    try:
        config = payload["config"]
        skeleton = payload["skeleton"]
        model = NeuralGIF(
            from_dict(ModelConfig, config["model"], "config.model"),
            SkeletonData(
                rest_joints=skeleton["rest_joints"].double().numpy(),
                joint_dirs=skeleton["joint_dirs"].double().numpy(),
                parents=tuple(int(p) for p in skeleton["parents"]),
            ),
        )
        model.load_state_dict(payload["state_dict"])
        raw = payload["info"]
        info = CheckpointInfo(
            betas=tuple(float(b) for b in raw["betas"]),
            bounds_margin=float(raw["bounds_margin"]),
            provenance=dict(raw["provenance"]),
            betas_range=tuple((float(lo), float(hi)) for lo, hi in raw.get("betas_range", ())),
        )
    except ConfigError as exc:  # e.g. a key of another ngif version's ModelConfig
        raise CheckpointError(f"{path}: its model config does not fit this ngif ({exc})") from exc
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CheckpointError(f"{path}: damaged ngif checkpoint ({message})") from exc
    return Checkpoint(model=model.eval(), config=config, info=info, training=payload.get("training"))
