"""Reading an ngif ``.onnx`` file and checking it against the export contract (and, where the
metadata records them, its digest and reference outputs: ``ngif_serve.engine.integrity``)."""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import onnx

from ngif_serve.engine.betas_range import BetasRange
from ngif_serve.engine.contract import (
    BETAS_RANGE_KEY,
    BOUNDS_MARGIN_KEY,
    DEFAULT_BETAS_KEY,
    FORMAT,
    FORMAT_KEY,
    INPUTS,
    JOINT_NAMES_KEY,
    JSON_KEYS,
    OPTIONAL_OUTPUTS,
    OUTPUTS,
    REQUIRED_KEYS,
    VERSION_KEY,
)
from ngif_serve.engine.integrity import DIGEST_KEY, REFERENCE_KEY, Run, digest_problem, reference_problem


class ModelError(Exception):
    """The model file is missing, unreadable, or breaks the contract."""


@dataclass(frozen=True)
class ModelInfo:
    """What the server needs to know about a loaded model."""

    path: str
    file_sha256: str
    version: str
    bounds_margin: float
    joint_names: list[str]
    default_betas: list[float]  # the subject's (``ngif.default_betas``; zeros when absent)
    betas_range: BetasRange | None  # the training betas' (``ngif.betas_range``; None: unknown)
    metadata: dict[str, Any]  # the ngif.* properties, JSON ones parsed
    outputs: tuple[str, ...]  # the contract's outputs the graph has, in contract order

    @property
    def network_normals(self) -> bool:
        """Whether the graph has a normals output (an ``ngif-export --sdf-only`` graph has not)."""
        return "normals" in self.outputs

    def betas_outside_training(self, betas: Sequence[float]) -> list[int]:
        """The components of ``betas`` outside the training range (none where the file has no range)."""
        return [] if self.betas_range is None else self.betas_range.outside(betas)


def _dims(value: onnx.ValueInfoProto) -> list[int | str]:
    shape = value.type.tensor_type.shape
    return [d.dim_value if d.HasField("dim_value") else (d.dim_param or "?") for d in shape.dim]


def _check_io(
    values: list[onnx.ValueInfoProto], expected: dict[str, list], kind: str, optional: tuple[str, ...] = ()
) -> tuple[str, ...]:
    """The names of ``expected`` in ``values``, each checked (type, shape); raises where one that is
    not ``optional`` is absent."""
    found = {v.name: v for v in values}
    present = tuple(name for name in expected if name in found or name not in optional)
    for name in present:
        dims = expected[name]
        if name not in found:
            raise ModelError(f"{kind} '{name}' missing (has {sorted(found)})")
        value = found[name]
        if value.type.tensor_type.elem_type != onnx.TensorProto.FLOAT:
            raise ModelError(f"{kind} '{name}' is not float32")
        got = _dims(value)
        fixed_ok = len(got) == len(dims) and all(
            isinstance(e, str) or g == e for g, e in zip(got, dims, strict=True)
        )
        if not fixed_ok:
            raise ModelError(f"{kind} '{name}' has shape {got}, expected {dims}")
    return present


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _default_betas(meta: dict[str, Any]) -> list[float]:
    """``ngif.default_betas`` (parsed) as 10 finite numbers; zeros when the key is absent."""
    betas = meta.get(DEFAULT_BETAS_KEY, [0.0] * 10)
    numbers = isinstance(betas, list) and len(betas) == 10 and all(_is_number(b) for b in betas)
    if not numbers:
        raise ModelError(f"{DEFAULT_BETAS_KEY} must be a JSON list of 10 finite numbers")
    return [float(b) for b in betas]


def _betas_range(meta: dict[str, Any]) -> BetasRange | None:
    """``ngif.betas_range`` (parsed): 10 pairs [min, max] of finite numbers; None when absent."""
    if BETAS_RANGE_KEY not in meta:
        return None
    pairs = meta[BETAS_RANGE_KEY]
    fits = (
        isinstance(pairs, list)
        and len(pairs) == 10
        and all(isinstance(p, list) and len(p) == 2 and all(_is_number(v) for v in p) for p in pairs)
        and all(lo <= hi for lo, hi in pairs)
    )
    if not fits:
        raise ModelError(f"{BETAS_RANGE_KEY} must be a JSON list of 10 pairs [min, max] of finite numbers")
    return BetasRange(tuple(float(lo) for lo, _ in pairs), tuple(float(hi) for _, hi in pairs))


def _metadata(model: onnx.ModelProto) -> tuple[dict[str, Any], float]:
    props = {p.key: p.value for p in model.metadata_props}
    absent = [k for k in REQUIRED_KEYS if k not in props]
    if absent:
        raise ModelError(f"metadata_props missing {absent}")
    if props[FORMAT_KEY] != FORMAT:
        raise ModelError(f"unsupported {FORMAT_KEY} {props[FORMAT_KEY]!r} (this server reads {FORMAT!r})")
    meta: dict[str, Any] = {k: v for k, v in props.items() if k.startswith("ngif.")}
    try:
        for key in (*JSON_KEYS, DEFAULT_BETAS_KEY, BETAS_RANGE_KEY, REFERENCE_KEY):
            if key in props:
                meta[key] = json.loads(props[key])
        margin = float(props[BOUNDS_MARGIN_KEY])
    except ValueError as exc:
        raise ModelError(f"bad metadata value: {exc}") from exc
    if not (math.isfinite(margin) and margin > 0):
        raise ModelError(f"{BOUNDS_MARGIN_KEY} must be a positive number, got {props[BOUNDS_MARGIN_KEY]!r}")
    names = meta[JOINT_NAMES_KEY]
    if not (isinstance(names, list) and len(names) == 24 and all(isinstance(n, str) for n in names)):
        raise ModelError(f"{JOINT_NAMES_KEY} must be a JSON list of 24 strings")
    return meta, margin


def read_model(path: str | Path) -> tuple[onnx.ModelProto, ModelInfo]:
    """Load ``path`` and check inputs, outputs and metadata; raises ``ModelError`` naming the file."""
    try:
        return _read(Path(path))
    except ModelError as exc:
        raise ModelError(f"{path}: {exc}") from exc


def _read(path: Path) -> tuple[onnx.ModelProto, ModelInfo]:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ModelError(f"cannot read model file ({exc.strerror or exc})") from exc
    try:
        model = onnx.load_from_string(data)
        onnx.checker.check_model(model)
    except Exception as exc:  # protobuf's DecodeError, onnx's ValidationError, ...
        first_line = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ModelError(f"not a valid ONNX model ({first_line})") from exc
    _check_io(list(model.graph.input), INPUTS, "input")
    outputs = _check_io(list(model.graph.output), OUTPUTS, "output", OPTIONAL_OUTPUTS)
    meta, margin = _metadata(model)
    problem = digest_problem(model, meta[DIGEST_KEY]) if DIGEST_KEY in meta else None
    if problem:
        raise ModelError(problem)
    info = ModelInfo(
        path=str(path),
        file_sha256=hashlib.sha256(data).hexdigest(),
        version=str(meta[VERSION_KEY]),
        bounds_margin=margin,
        joint_names=list(meta[JOINT_NAMES_KEY]),
        default_betas=_default_betas(meta),
        betas_range=_betas_range(meta),
        metadata=meta,
        outputs=outputs,
    )
    return model, info


def check_reference(info: ModelInfo, run: Run) -> None:
    """``ModelError`` when ``run`` (the loaded graph) does not give the outputs recorded at export."""
    problem = reference_problem(info.metadata[REFERENCE_KEY], run) if REFERENCE_KEY in info.metadata else None
    if problem:
        raise ModelError(f"{info.path}: {problem}")
