"""Typed run configuration: the model sizes, the sampling, and the stages with their loss weights.

A JSON config file overrides any subset of `RunConfig` (`ngif-train --print-config` shows all of
it); `stages`, being a list, is replaced whole.
"""

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ngif_train.model.config import ConfigError, ModelConfig, from_dict, to_dict

NETWORKS = ("skinning", "displacement", "sdf", "normals", "shape_displacement")


@dataclass(frozen=True)
class LossWeights:
    """Weights of the loss terms (docs/training.md); a term with weight 0 is not computed.

    sdf: L1 between predicted and true signed distance of the SDF samples and of surface points
    (distance 0), each sample weighed by the stage's `sdf_falloff`; skinning: squared error of f_w's
    weights on body points, summed over joints; skinning_free: the same on every SDF, surface and box
    sample against the diffused body weights (`ngif_train.training.diffused_weights`: smooth in the
    space around the body, so the space between the legs blends both legs and loose clothing un-poses
    without tearing); canonical: squared distance between body points un-posed with f_w's and with the
    true weights; unposing: the same distance, not squared (metres): a square spends f_w on the few
    worst points and lets it move the many that the prior un-poses exactly, the plain distance keeps
    those; residual: mean square of f_w's residual logits on the skinning prior over every SDF,
    surface and box sample (keeps the mapping the prior's wherever the data does not ask otherwise);
    displacement: ‖Δp̄‖²; normals: 1 − nᵀn* on samples with |d*| < `TrainConfig.normal_band`;
    sdf_clamped: mean |clamp(d, ±c) − clamp(d*, ±c)| with c = the stage's `sdf_clamp`, every sample
    at full weight (DeepSDF's truncated L1): it asks free space only to lie c beyond the surface on
    the right side, so with a falloff on `sdf` the air stays supervised against debris.
    """

    sdf: float = 0.0
    sdf_clamped: float = 0.0
    skinning: float = 0.0
    skinning_free: float = 0.0
    canonical: float = 0.0
    unposing: float = 0.0
    residual: float = 0.0
    displacement: float = 0.0
    normals: float = 0.0

    def drives_training(self) -> bool:
        """Whether some term that fits a network has a positive weight (‖Δp̄‖² alone only shrinks)."""
        return any(
            (
                self.sdf,
                self.sdf_clamped,
                self.skinning,
                self.skinning_free,
                self.canonical,
                self.unposing,
                self.normals,
            )
        )

    def queries_fields(self) -> bool:
        """Whether some term needs the full query of the sample points (un-posing, f_def, f_CSDF,
        f_norm), not f_w's weights alone."""
        return bool(self.sdf or self.sdf_clamped or self.normals or self.displacement)


@dataclass(frozen=True)
class StageConfig:
    """One training stage: which networks learn, for how many steps, at which learning rate
    (cosine from `lr` to `lr_final`), with which losses; `displacement` runs f_def (and f_def-β);
    `sdf_falloff` τ (m) weighs each sample of the sdf loss min(1, τ/|d*|) (None: 1), `sdf_clamp` is
    the c (m) of the sdf_clamped loss."""

    name: str
    steps: int
    train: tuple[str, ...]
    lr: float
    lr_final: float
    losses: LossWeights
    displacement: bool = False
    sdf_falloff: float | None = None
    sdf_clamp: float = 0.02


def default_stages() -> tuple[StageConfig, ...]:
    """f_w alone, then f_CSDF with f_w frozen, then f_CSDF + f_def, then f_norm. The paper trains
    f_w + f_CSDF together in the second stage; on a fixed mapping f_CSDF fits far better
    (docs/training.md)."""
    skinning = LossWeights(unposing=30.0, residual=0.1)
    return (
        StageConfig("skinning", 3000, ("skinning",), 2e-3, 2e-4, skinning),
        StageConfig("sdf", 6000, ("sdf",), 1e-3, 1e-4, LossWeights(sdf=1.0)),
        StageConfig(
            "displacement",
            4000,
            ("sdf", "displacement"),
            5e-4,
            2e-5,
            LossWeights(sdf=1.0, displacement=1.0),
            displacement=True,
        ),
        StageConfig("normals", 1000, ("normals",), 1e-3, 1e-4, LossWeights(normals=1.0), displacement=True),
    )


@dataclass(frozen=True)
class TrainConfig:
    """Sampling per step, checkpointing and the stages."""

    seed: int = 0
    frames_per_step: int = 4
    points_per_frame: int = 1024  # SDF samples per frame and step
    near_fraction: float = 0.5  # of them drawn from the σ = 0.01 samples
    surface_points_per_frame: int = 256  # scan-surface points (distance 0, with normals)
    body_points_per_frame: int = 512  # body-surface points with skinning weights
    garment_unposing: bool = False  # the un-posing losses also see scan-surface points
    garment_weights: str = "nearest"  # their targets: "nearest" body vertex's or "diffused" body weights
    garment_reach: float | None = None  # m: only scan-surface points this close to the body (None: all)
    box_points_per_frame: int = 256  # points uniform in the meshing box, with their SDF
    box_samples: int = 8192  # box points drawn per frame when the data is loaded (0: none)
    exclude_motions: tuple[str, ...] = ()  # training motions of the data left out (each must be one)
    normal_band: float = 0.01  # δ (m): the normal loss uses samples with |d*| < δ
    cache_weights: bool = True  # while f_w is frozen, its weights of each sample computed once
    bounds_pad: float = 0.05  # m added to the largest excursion of the surface from the joints' box
    checkpoint_every: int = 250
    log_every: int = 10
    stages: tuple[StageConfig, ...] = field(default_factory=default_stages)

    @property
    def query_points_per_frame(self) -> int:
        """Points per frame and step whose blend weights a step needs: the SDF, surface and box
        samples (`TrainingData.sample` draws them; the body points carry their own weights)."""
        return self.points_per_frame + self.surface_points_per_frame + self.box_points_per_frame

    @property
    def total_steps(self) -> int:
        return sum(s.steps for s in self.stages)


@dataclass(frozen=True)
class RunConfig:
    """Everything a run needs besides the data."""

    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def to_json(self) -> str:
        return json.dumps(to_dict(self), indent=2) + "\n"


def check_config(config: RunConfig) -> None:
    """ConfigError for settings that cannot work together."""
    t = config.train
    present = {name for name in NETWORKS if name == "sdf" or getattr(config.model, name) is not None}
    if not t.stages:
        raise ConfigError("train.stages: at least one stage is needed")
    if t.garment_weights not in ("nearest", "diffused"):
        raise ConfigError(f"train.garment_weights: {t.garment_weights!r}; choose nearest or diffused")
    if t.garment_reach is not None and t.garment_reach <= 0:
        raise ConfigError("train.garment_reach must be > 0 (metres) or null")
    for i, stage in enumerate(t.stages):
        where = f"train.stages[{i}] ({stage.name})"
        if stage.steps < 1:
            raise ConfigError(f"{where}: steps must be ≥ 1")
        if not 0 < stage.lr_final <= stage.lr:
            raise ConfigError(f"{where}: need 0 < lr_final ≤ lr")
        unknown = [n for n in stage.train if n not in NETWORKS]
        if unknown:
            raise ConfigError(
                f"{where}: unknown network(s) {', '.join(unknown)} (known: {', '.join(NETWORKS)})"
            )
        missing = [n for n in stage.train if n not in present]
        if missing:
            raise ConfigError(f"{where}: trains {', '.join(missing)}, which the model config switches off")
        w = stage.losses
        mapping = (w.skinning, w.skinning_free, w.canonical, w.unposing, w.residual)
        if any(mapping) and "skinning" not in present:
            raise ConfigError(f"{where}: skinning losses need the skinning network")
        if w.residual and config.model.skinning_prior is None:
            raise ConfigError(f"{where}: the residual loss needs the skinning prior (model.skinning_prior)")
        if w.normals and "normals" not in present:
            raise ConfigError(f"{where}: the normal loss needs the normal network")
        if not w.drives_training():
            raise ConfigError(f"{where}: no loss term has a positive weight")
        if stage.sdf_falloff is not None and not stage.sdf_falloff > 0.0:
            raise ConfigError(f"{where}: sdf_falloff must be > 0 (metres) or null")
        if not stage.sdf_clamp > 0.0:
            raise ConfigError(f"{where}: sdf_clamp must be > 0 (metres)")
    for name, value in (
        ("frames_per_step", t.frames_per_step),
        ("points_per_frame", t.points_per_frame),
        ("checkpoint_every", t.checkpoint_every),
        ("log_every", t.log_every),
    ):
        if value < 1:
            raise ConfigError(f"train.{name} must be ≥ 1")
    if not 0.0 <= t.near_fraction <= 1.0:
        raise ConfigError("train.near_fraction must be in [0, 1]")


# `train` keys that ngif before 2026-12-24 held once for all stages and each stage now holds
MOVED_TO_STAGES = ("sdf_falloff", "sdf_clamp")


def run_config(raw: Any, where: str = "config") -> RunConfig:
    """A RunConfig from its JSON form (a config file, a checkpoint's stored config), also as an
    older ngif wrote it: a `train.sdf_falloff` or `train.sdf_clamp` goes to every stage that does
    not set its own (the default stages when the config lists none), which is what it meant."""
    train = raw.get("train") if isinstance(raw, dict) else None
    if isinstance(train, dict) and any(k in train for k in MOVED_TO_STAGES):
        moved = {k: train[k] for k in MOVED_TO_STAGES if k in train}
        rest = {k: v for k, v in train.items() if k not in moved}
        if "stages" not in rest:
            rest["stages"] = [{**to_dict(s), **moved} for s in default_stages()]
        elif isinstance(rest["stages"], list):
            rest["stages"] = [{**moved, **s} if isinstance(s, dict) else s for s in rest["stages"]]
        raw = {**raw, "train": rest}
    return from_dict(RunConfig, raw, where)


def load_config(path: Path | None) -> RunConfig:
    """The default config, overridden by the JSON file at `path`; checked."""
    if path is None:
        config = RunConfig()
    else:
        try:
            raw = json.loads(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{path}: not a readable JSON config ({exc})") from exc
        config = run_config(raw, str(path))
    check_config(config)
    return config
