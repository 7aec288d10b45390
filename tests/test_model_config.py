"""Typed configs: JSON round trip, strict parsing, consistency checks, FLOPs of the default model."""

import json
from dataclasses import replace

import pytest
import torch
from torch.utils.flop_counter import FlopCounterMode

from ngif_train.body.mannequin import load_mannequin
from ngif_train.model.config import ConfigError, ModelConfig, from_dict, to_dict
from ngif_train.model.flops import count_flops
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.training.config import LossWeights, RunConfig, check_config, load_config, run_config


def test_run_config_json_round_trip_and_partial_override(tmp_path) -> None:
    config = RunConfig()
    assert from_dict(RunConfig, json.loads(config.to_json())) == config
    path = tmp_path / "c.json"
    sdf = {"width": 64, "depth": 2, "octaves": 3}
    path.write_text(json.dumps({"model": {"sdf": sdf}, "train": {"seed": 3}}))
    loaded = load_config(path)
    assert loaded.model.sdf.width == 64 and loaded.train.seed == 3
    assert loaded.model.skinning == ModelConfig().skinning


def test_an_older_configs_train_wide_sdf_settings_move_into_its_stages(tmp_path) -> None:
    """Before 2026-12-24 `sdf_falloff` and `sdf_clamp` were `train` keys for every stage; such a
    config (a run's config.json, a checkpoint's stored one) still loads, with the same meaning."""
    stages = [to_dict(s) for s in RunConfig().train.stages]
    del stages[1]["sdf_clamp"]
    del stages[2]["sdf_falloff"], stages[2]["sdf_clamp"]
    stages[3]["sdf_clamp"] = 0.05  # a stage's own value stays
    path = tmp_path / "old.json"
    path.write_text(json.dumps({"train": {"sdf_falloff": 0.005, "sdf_clamp": 0.1, "stages": stages}}))
    loaded = load_config(path).train.stages
    assert [s.sdf_falloff for s in loaded] == [None, None, 0.005, None]
    assert [s.sdf_clamp for s in loaded] == [0.02, 0.1, 0.1, 0.05]
    defaults = run_config({"train": {"sdf_falloff": 0.005}}).train.stages  # no stages: the defaults'
    assert [s.sdf_falloff for s in defaults] == [0.005] * len(RunConfig().train.stages)
    with pytest.raises(ConfigError, match="unknown key"):
        run_config({"train": {"sdf_clamp": 0.1, "stages": [{**stages[0], "sdf_clampp": 1.0}]}})


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        ({"train": {"sede": 1}}, "unknown key(s) sede"),
        ({"train": {"seed": "1"}}, "train.seed: expected int"),
        ({"train": {"seed": True}}, "train.seed: expected int"),
        ({"model": {"sdf": {"width": 0, "depth": 2, "octaves": 2}}}, "net sizes must be positive"),
        ({"train": {"stages": []}}, "at least one stage"),
        ({"model": {"normals": None}}, "trains normals, which the model config switches off"),
    ],
)
def test_bad_configs_fail_with_one_line(tmp_path, raw: dict, message: str) -> None:
    path = tmp_path / "c.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_nan_in_config_is_rejected() -> None:
    with pytest.raises(ConfigError, match="finite"):
        from_dict(ModelConfig, {"base_frequency": float("nan")})


def _stage(i: int, **changes) -> RunConfig:
    """The default run config with stage `i` changed."""
    config = RunConfig()
    stages = list(config.train.stages)
    stages[i] = replace(stages[i], **changes)
    return replace(config, train=replace(config.train, stages=tuple(stages)))


def _train(**changes) -> RunConfig:
    config = RunConfig()
    return replace(config, train=replace(config.train, **changes))


ONE_CHANGE = {
    "no steps": (_stage(0, steps=0), "steps must be ≥ 1"),
    "lr rises": (_stage(0, lr_final=1.0), "lr_final ≤ lr"),
    "unknown network": (_stage(0, train=("skinning", "colour")), "unknown network(s) colour"),
    "no loss": (_stage(3, losses=LossWeights(displacement=1.0)), "no loss term has a positive weight"),
    "no prior": (replace(RunConfig(), model=replace(ModelConfig(), skinning_prior=None)), "skinning prior"),
    "no skinning net": (
        replace(_stage(0, train=("sdf",)), model=replace(ModelConfig(), skinning=None)),
        "skinning losses need the skinning network",
    ),
    "no frames": (_train(frames_per_step=0), "frames_per_step must be ≥ 1"),
    "near fraction": (_train(near_fraction=1.5), "near_fraction must be in [0, 1]"),
}


@pytest.mark.parametrize("name", ONE_CHANGE)
def test_the_default_config_passes_and_each_check_rejects_one_change(name: str) -> None:
    check_config(RunConfig())  # the baseline each case changes in one place
    config, message = ONE_CHANGE[name]
    with pytest.raises(ConfigError) as err:
        check_config(config)
    assert message in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("gravity", [False, True])
def test_default_sdf_path_is_under_half_a_mflop_and_matches_a_flop_counter(gravity: bool) -> None:
    config = ModelConfig(gravity_input=gravity)  # the dress recipe adds gravity to the defaults
    flops = count_flops(config)
    assert flops.sdf_path <= 500_000  # the fidelity issue's budget
    model = NeuralGIF(config, load_mannequin().skeleton)
    n = 4096
    with FlopCounterMode(display=False) as counter, torch.no_grad():
        model.sdf(torch.randn(n, 3), torch.zeros(72), torch.zeros(10), torch.zeros(3))
    measured = counter.get_total_flops() / n
    assert abs(measured - flops.sdf_path) / flops.sdf_path < 0.01
    with FlopCounterMode(display=False) as counter, torch.no_grad():
        model.sdf_and_normals(torch.randn(n, 3), torch.zeros(72), torch.zeros(10), torch.zeros(3))
    with_normals = flops.sdf_path + flops.normals
    assert abs(counter.get_total_flops() / n - with_normals) / with_normals < 0.01
