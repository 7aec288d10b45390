"""Typed configuration of the Neural-GIF networks, with strict JSON-friendly (de)serialisation.

Default sizes are chosen for CPU serving (docs/model.md): a grid SDF query runs the skinning
prior, f_w, f_def and f_CSDF at ≈ 0.47 MFLOP per point (`ngif_train.model.flops`); the normal net
runs only on mesh vertices.
"""

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from typing import Any, TypeVar

from ngif_train.errors import NgifError

T = TypeVar("T")


class ConfigError(NgifError, ValueError):
    """A configuration that is malformed or does not fit; its message is one line."""


@dataclass(frozen=True)
class NetConfig:
    """One MLP: `depth` hidden layers of `width` (residual from the second on), and the number of
    positional-encoding octaves of its point input (frequencies π·2^k rad/m, k < `octaves`)."""

    width: int
    depth: int
    octaves: int

    def __post_init__(self) -> None:
        if self.width < 1 or self.depth < 1 or self.octaves < 0:
            raise ConfigError(
                f"net sizes must be positive (width {self.width}, depth {self.depth}, octaves {self.octaves})"
            )


@dataclass(frozen=True)
class PriorConfig:
    """The skinning prior f_w is a residual on: with `anchors` = 0 the body parts' capsules
    (`ngif_train.model.skinning_prior`), otherwise that many posed body vertices
    (`ngif_train.model.anchor_prior`). Its kernel width is `floor` + `spread` · (distance to the
    nearest capsule or anchor); f_w's residual logits are `residual_bound` · tanh(g / `residual_bound`).
    `arm_reach` (metres, anchors only; None: off): where the legs are nearer than the torso, an
    arm's anchors claim only the points within that distance, so a dress that a hand hovers over
    keeps the legs' weights (`ngif_train.model.anchor_prior`)."""

    floor: float = 0.005
    spread: float = 0.5
    residual_bound: float = 4.0
    anchors: int = 0
    arm_reach: float | None = None

    def __post_init__(self) -> None:
        if self.floor <= 0 or self.spread < 0 or self.residual_bound <= 0 or self.anchors < 0:
            raise ConfigError(
                f"skinning prior: need floor > 0, spread ≥ 0, residual_bound > 0, anchors ≥ 0 ({self})"
            )
        if self.arm_reach is not None and (self.arm_reach <= 0 or not self.anchors):
            raise ConfigError(f"skinning prior: arm_reach needs anchors and a reach > 0 ({self})")


@dataclass(frozen=True)
class BodyFillConfig:
    """The query-time bound that keeps the posed body's interior solid (`ngif_train.model.body_fill`):
    `anchors` posed body vertices; a point more than about `margin` metres under its nearest
    anchor's tangent plane is inside; `cone` keeps points beside an anchor (not under it) out."""

    anchors: int = 2048
    margin: float = 0.015
    cone: float = 1.0
    pose_burial: bool = False  # drop anchors that the pose pushes inside another part

    def __post_init__(self) -> None:
        if self.anchors < 1 or self.margin <= 0 or self.cone < 0:
            raise ConfigError(f"body fill: need anchors ≥ 1, margin > 0, cone ≥ 0 ({self})")


@dataclass(frozen=True)
class ModelConfig:
    """Sizes of the four Neural-GIF networks (None switches a network off).

    skinning: f_w (None: blend weights come from outside, e.g. the nearest body vertex, ablation a);
    displacement: f_def; sdf: f_CSDF; normals: f_norm; shape_displacement: the multi-subject
    f_def-β(p̄, β), off by default (a single subject has one β); skinning_parts: f_w is 24 part
    fields, each an MLP of `skinning`'s size on the point in its joint's frame
    (`ngif_train.model.part_skinning`); off (the default), it is the paper's one MLP of the posed
    point and its distances to the posed joints. skinning_prior: f_w's output is a bounded
    residual on smooth body weights, w = softmax(log(w_prior + ε) + Δ) (None: the paper's plain
    softmax of f_w). pose_chain: the pose conditioning is w'∘θ with w' = w summed down the
    kinematic chain (`ngif_train.model.features.chain_matrix`); off, the paper's w∘θ.
    cycle_gate: a posed point whose un-posing is inconsistent — re-posed from its canonical place
    with the prior's canonical weights it lands more than `cycle_gate` metres plus its distance
    away — is outside (`ngif_train.model.neural_gif`); None (the default) switches the gate off.
    cycle_feature: that cycle distance is an input of f_CSDF and f_norm (needs the skinning prior;
    ignored without). body_fill: at query time, points well inside the posed body are inside
    (d ← min(d, f), `ngif_train.model.body_fill`); None (the default) switches it off.
    betas_input: a multi-shape model (the paper's §3.4): β is an input of f_w,
    f_def, f_CSDF and f_norm, and the skinning prior's canonical geometry follows β (fitted
    linearly over the training bodies, `ngif_train.model.shape_fit`); off, one body shape.
    shape_map: a multi-shape model's canonical space is the mean training shape's rest pose,
    reached from a body's own by per-joint affine maps fitted to the training bodies
    (`ngif_train.model.shape_map`); off, each body's own rest pose (f_def-β learns the offset).
    gravity_input: the direction of gravity in the root joint's frame, R₀ᵀ(0, −1, 0), is an input
    of f_def, f_CSDF and f_norm, so a garment that hangs plumb while the pelvis tilts can be
    learned; it is unchanged by turns about the vertical, which still move the surface rigidly.
    Off, the root orientation reaches no network (the paper's w∘θ).
    """

    skinning: NetConfig | None = field(default_factory=lambda: NetConfig(width=128, depth=4, octaves=4))
    displacement: NetConfig | None = field(default_factory=lambda: NetConfig(width=128, depth=3, octaves=5))
    sdf: NetConfig = field(default_factory=lambda: NetConfig(width=160, depth=4, octaves=6))
    normals: NetConfig | None = field(default_factory=lambda: NetConfig(width=128, depth=3, octaves=6))
    shape_displacement: NetConfig | None = None
    skinning_parts: bool = False  # f_w is 24 per-joint MLPs of the point in their joint's frame
    skinning_prior: PriorConfig | None = field(
        default_factory=lambda: PriorConfig(floor=0.005, spread=0.1, anchors=1024)
    )
    pose_chain: bool = True  # w∘θ weighs each joint by the point's weight on it and on its descendants
    cycle_gate: float | None = None  # m: sdf ≥ (cycle distance − this) (needs the skinning prior)
    cycle_feature: bool = True  # the cycle distance is an input of f_CSDF and f_norm
    body_fill: BodyFillConfig | None = None  # query time: the posed body's interior is inside
    betas_input: bool = False  # multi-shape: β conditions every network and the prior
    shape_map: bool = False  # multi-shape: canonical space is the mean shape's (needs betas_input)
    gravity_input: bool = False  # gravity in the root frame conditions f_def, f_CSDF and f_norm
    base_frequency: float = math.pi  # rad/m of the lowest octave
    leaky_slope: float = 0.1

    def __post_init__(self) -> None:
        if self.betas_input and self.skinning_parts:
            raise ConfigError("model.betas_input does not support skinning_parts (per-joint f_w)")
        if self.shape_map and not self.betas_input:
            raise ConfigError("model.shape_map needs a multi-shape model (model.betas_input)")


def to_dict(config: Any) -> dict[str, Any]:
    """A (nested) config dataclass as plain JSON-compatible data."""
    return dataclasses.asdict(config)


def from_dict(cls: type[T], data: Any, where: str = "config") -> T:
    """Build dataclass `cls` from `data`, checking keys and types; ConfigError naming the key otherwise.

    Missing keys take their defaults, so a config file only needs the values it changes.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected an object, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}")
    values = {k: _value(hints[k], v, f"{where}.{k}") for k, v in data.items()}
    try:
        return cls(**values)
    except TypeError as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def _value(hint: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    if origin in (types.UnionType, typing.Union):
        options = typing.get_args(hint)
        if value is None and type(None) in options:
            return None
        (inner,) = [o for o in options if o is not type(None)]
        return _value(inner, value, where)
    if dataclasses.is_dataclass(hint):
        return from_dict(hint, value, where)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__}")
        (inner, _) = typing.get_args(hint)
        return tuple(_value(inner, v, f"{where}[{i}]") for i, v in enumerate(value))
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected an object, got {type(value).__name__}")
        _, inner = typing.get_args(hint)
        return {str(k): _value(inner, v, f"{where}.{k}") for k, v in value.items()}
    if hint is float and isinstance(value, int | float) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise ConfigError(f"{where}: must be finite, got {value}")
        return float(value)
    if hint in (int, str, bool) and type(value) is hint:
        return value
    raise ConfigError(f"{where}: expected {getattr(hint, '__name__', hint)}, got {value!r}")
