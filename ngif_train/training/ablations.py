"""The ablations of the paper's Table 2, as transformations of a run config.

    (a) nearest_weights  canonical SDF with nearest-body skinning weights instead of f_w
                         (no f_w, no f_def, no f_norm)
    (b) no_displacement  f_w + canonical SDF, without the displacement and normal networks
    (c) full             the full model

Each network an ablation switches off is removed from every stage; a stage left with nothing
to train is dropped, so the canonical SDF keeps the same number of training steps.
"""

from dataclasses import replace

from ngif_train.model.config import ConfigError, ModelConfig
from ngif_train.training.config import RunConfig, StageConfig, check_config

ABLATIONS = ("full", "nearest_weights", "no_displacement")
LABELS = {
    "full": "(c) full model",
    "nearest_weights": "(a) nearest-body weights",
    "no_displacement": "(b) no f_def / f_norm",
}
_NEEDS = {
    "skinning": ("skinning", "skinning_free", "canonical", "unposing", "residual"),
    "displacement": ("displacement",),
    "normals": ("normals",),
}


def variant(model: ModelConfig) -> str:
    """Which ablation a model config is."""
    if model.skinning is None:
        return "nearest_weights"
    if model.displacement is None and model.normals is None:
        return "no_displacement"
    return "full"


def ablation_config(config: RunConfig, name: str) -> RunConfig:
    """`config` turned into ablation `name` (one of ABLATIONS)."""
    if name not in ABLATIONS:
        raise ConfigError(f"unknown ablation {name!r}; choose from {', '.join(ABLATIONS)}")
    if name == "full":
        return config
    off = (
        ("skinning", "displacement", "normals") if name == "nearest_weights" else ("displacement", "normals")
    )
    model = replace(config.model, **dict.fromkeys(off))
    stages = tuple(s for s in (_without(stage, off) for stage in config.train.stages) if s is not None)
    out = replace(config, model=model, train=replace(config.train, stages=stages))
    check_config(out)
    return out


def _without(stage: StageConfig, off: tuple[str, ...]) -> StageConfig | None:
    train = tuple(n for n in stage.train if n not in off)
    dropped = [term for net in off for term in _NEEDS[net]]
    losses = replace(stage.losses, **dict.fromkeys(dropped, 0.0))
    if not train or not losses.drives_training():
        return None
    return replace(
        stage, train=train, losses=losses, displacement=stage.displacement and "displacement" not in off
    )
