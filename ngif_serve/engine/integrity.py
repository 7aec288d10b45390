"""Integrity of an exported graph: ``ngif-export`` records a digest of the graph and the outputs at
fixed reference inputs in the metadata; the server checks both at load, each when present (graphs
exported before these keys existed have neither and are served unverified). The outputs are
checked on the backend that will serve them, within the export parity bounds, so a backend whose
arithmetic strays further is refused too."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from typing import Any

import numpy as np
import onnx

from ngif_serve.engine.contract import DIGEST_KEY, INPUTS, REFERENCE_KEY

# The export parity bounds (``ngif_export.parity``): the graph vs torch, and at load any backend vs
# the outputs recorded at export.
SDF_TOLERANCE = 1e-4  # metres
ANGLE_TOLERANCE_DEG = 0.1  # between normals
CHECKED = ("sdf", "normals")
LATTICE = (0.25, 0.5, 0.75)  # reference points per axis, as fractions of the posed joints' box
# A mild pose: every component nonzero (so a corrupted weight on any pose input shows), each at most
# 0.2 rad, so blends of the joint rotations stay well conditioned and CPUs differ by round-off only.
REFERENCE_POSE = 0.2 * np.sin(1.7 * np.arange(72) + 0.3)
Run = Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]]  # feeds → outputs (at least CHECKED's)
# (``integrity_metadata``'s also gives ``joints``)


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles (degrees) between rows of a and b, accurate for tiny angles."""
    a, b = a.astype(np.float64), b.astype(np.float64)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), (a * b).sum(-1)))


def graph_digest(model: onnx.ModelProto) -> str:
    """SHA-256 of the serialized graph (nodes, weights, inputs, outputs): all but the metadata."""
    return hashlib.sha256(model.graph.SerializeToString()).hexdigest()


def reference_feeds(run: Run, betas: Any) -> dict[str, np.ndarray]:
    """``REFERENCE_POSE``, ``betas``, no translation, and a 3×3×3 lattice of points inside the box of
    the joints ``run`` poses there (so inside the body, where the network was trained)."""
    feeds = {
        "points": np.zeros((1, 3), np.float32),
        "pose": REFERENCE_POSE.astype(np.float32),
        "betas": np.asarray(betas, dtype=np.float32).reshape(10),
        "transl": np.zeros(3, np.float32),
    }
    joints = np.asarray(run(feeds)["joints"], dtype=np.float64)
    lo, hi = joints.min(0), joints.max(0)
    axes = [lo[i] + (hi[i] - lo[i]) * np.asarray(LATTICE) for i in range(3)]
    feeds["points"] = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3).astype(np.float32)
    return feeds


def integrity_metadata(model: onnx.ModelProto, run: Run, betas: Any) -> dict[str, str]:
    """The two keys for ``model``: its digest, and the reference feeds with ``run``'s outputs there."""
    feeds = reference_feeds(run, betas)
    outputs = run(feeds)
    record = {k: v.tolist() for k, v in feeds.items()}
    record.update({k: outputs[k].tolist() for k in CHECKED if k in outputs})
    return {DIGEST_KEY: graph_digest(model), REFERENCE_KEY: json.dumps(record)}


def digest_problem(model: onnx.ModelProto, recorded: str) -> str | None:
    """Why ``model`` is not the graph whose digest was ``recorded`` (None: it is)."""
    if graph_digest(model) == recorded:
        return None
    return f"the graph differs from the exported one ({DIGEST_KEY} does not match): weights or nodes changed"


def reference_problem(record: Any, run: Run) -> str | None:
    """Why ``run`` does not give the outputs in ``record`` (``REFERENCE_KEY`` parsed; None: it does)."""
    try:
        feeds = {k: np.asarray(record[k], dtype=np.float32) for k in INPUTS}
        expected = {k: np.asarray(record[k], dtype=np.float32) for k in CHECKED if k in record}
    except (KeyError, TypeError, ValueError) as exc:
        return f"bad {REFERENCE_KEY} ({type(exc).__name__})"
    outputs = run(feeds)
    errors = []
    if "sdf" in expected:
        error = _largest(lambda got, want: np.abs(got - want), outputs["sdf"], expected["sdf"])
        if not error <= SDF_TOLERANCE:  # NaN fails too
            errors.append(f"max |Δsdf| {error:.3g} m > {SDF_TOLERANCE:g} m")
    if "normals" in expected:
        error = _largest(angle_deg, outputs["normals"], expected["normals"])
        if not error <= ANGLE_TOLERANCE_DEG:
            errors.append(f"max normals angle {error:.3g}° > {ANGLE_TOLERANCE_DEG:g}°")
    if not errors:
        return None
    return f"outputs at the reference inputs differ from those recorded at export ({'; '.join(errors)})"


def _largest(
    error: Callable[[np.ndarray, np.ndarray], np.ndarray], got: np.ndarray, want: np.ndarray
) -> float:
    """The largest ``error`` between ``got`` and ``want``; NaN where their shapes differ."""
    return float(error(got, want).max()) if got.shape == want.shape else np.nan
