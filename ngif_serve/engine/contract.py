"""The export contract, defined once: the inputs, outputs and ``ngif.*`` metadata of an ngif ``.onnx``
file. ``ngif-export`` writes it, the server checks it (``model_file``) and the tests' fake model is
built from it. Torch-free; imports nothing of ours."""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from typing import Any

FORMAT = "1"
POINTS = "N"  # the one dynamic axis: the number of query points
Shape = list[int | str]
INPUTS: dict[str, Shape] = {"points": [POINTS, 3], "pose": [72], "betas": [10], "transl": [3]}
OUTPUTS: dict[str, Shape] = {"sdf": [POINTS], "normals": [POINTS, 3], "joints": [24, 3]}
OPTIONAL_OUTPUTS = ("normals",)  # an ``ngif-export --sdf-only`` graph has no normal network
SDF_ONLY_OUTPUTS = tuple(name for name in OUTPUTS if name not in OPTIONAL_OUTPUTS)

VERSION_KEY = "ngif.version"
FORMAT_KEY = "ngif.format"
CONFIG_KEY = "ngif.config"
CHECKPOINT_KEY = "ngif.checkpoint_sha256"
CONVENTIONS_KEY = "ngif.conventions"
JOINT_NAMES_KEY = "ngif.joint_names"
BOUNDS_MARGIN_KEY = "ngif.bounds_margin"
DEFAULT_BETAS_KEY = "ngif.default_betas"  # optional: older files lack it
BETAS_RANGE_KEY = "ngif.betas_range"  # optional: per-component [min, max] of the training betas
OUTPUTS_KEY = "ngif.outputs"
PROVENANCE_KEY = "ngif.provenance"
DIGEST_KEY = "ngif.graph_sha256"  # optional, with REFERENCE_KEY: see ``integrity``
REFERENCE_KEY = "ngif.reference"
JSON_KEYS = (CONFIG_KEY, CONVENTIONS_KEY, JOINT_NAMES_KEY)
REQUIRED_KEYS = (VERSION_KEY, FORMAT_KEY, CHECKPOINT_KEY, BOUNDS_MARGIN_KEY, *JSON_KEYS)

CONVENTIONS = {
    "units": "metres",
    "up": "+y",
    "facing": "+z in the zero pose",
    "pose": "72 SMPL axis-angle values (radians), 24 joints in SMPL order, root first",
    "betas": "10 shape coefficients",
    "transl": "3, added to the root joint (metres)",
    "sdf": "signed distance in metres, negative inside",
    "normals": "posed world space, unit length",
}


def dynamic_axes(names: Iterable[str]) -> dict[str, dict[int, str]]:
    """The named axes of the inputs and outputs in ``names`` (as ``torch.onnx.export`` takes them)."""
    shapes = INPUTS | OUTPUTS
    axes = {name: {i: d for i, d in enumerate(shapes[name]) if isinstance(d, str)} for name in names}
    return {name: named for name, named in axes.items() if named}


def contract_metadata(
    *,
    version: str,
    config: dict[str, Any],
    checkpoint_sha256: str,
    joint_names: Sequence[str],
    bounds_margin: float,
    default_betas: Sequence[float],
    betas_range: Sequence[tuple[float, float]],
    outputs: Sequence[str],
    provenance: dict[str, Any],
) -> dict[str, str]:
    """The ``ngif.*`` metadata_props of a graph (strings, JSON where structured); ``betas_range``:
    10 pairs (min, max), the betas the model was trained on."""
    return {
        VERSION_KEY: version,
        FORMAT_KEY: FORMAT,
        CONFIG_KEY: json.dumps(config, sort_keys=True),
        CHECKPOINT_KEY: checkpoint_sha256,
        CONVENTIONS_KEY: json.dumps(CONVENTIONS, sort_keys=True),
        JOINT_NAMES_KEY: json.dumps(list(joint_names)),
        BOUNDS_MARGIN_KEY: repr(float(bounds_margin)),
        DEFAULT_BETAS_KEY: json.dumps([float(b) for b in default_betas]),
        BETAS_RANGE_KEY: json.dumps([[float(lo), float(hi)] for lo, hi in betas_range]),
        OUTPUTS_KEY: json.dumps(list(outputs)),
        PROVENANCE_KEY: json.dumps(provenance, sort_keys=True, default=str),
    }
