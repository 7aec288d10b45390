"""Checkpoints: exact round trip, and one clear line for missing, truncated or foreign files."""

import pytest
import torch

from ngif_train.body.mannequin import load_mannequin
from ngif_train.model.checkpoint import CheckpointError, CheckpointInfo, load_checkpoint, save_checkpoint
from ngif_train.model.config import ModelConfig, NetConfig, to_dict
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.training.config import RunConfig


def _saved(tmp_path, model_config: ModelConfig):
    torch.manual_seed(0)
    model = NeuralGIF(model_config, load_mannequin().skeleton)
    config = RunConfig(model=model_config)
    info = CheckpointInfo(
        betas=(0.0,) * 10,
        bounds_margin=0.3,
        provenance={"steps": 5},
    )
    path = tmp_path / "m.pt"
    save_checkpoint(path, model, to_dict(config), info)
    return model, path, info


@pytest.mark.parametrize("shape_net", [None, NetConfig(width=16, depth=2, octaves=2)])
def test_round_trip_gives_identical_outputs(tmp_path, shape_net) -> None:
    model, path, info = _saved(tmp_path, ModelConfig(shape_displacement=shape_net))
    loaded = load_checkpoint(path)
    assert loaded.info == info and loaded.training is None
    args = (torch.randn(100, 3) * 0.5, torch.randn(72) * 0.3, torch.randn(10), torch.randn(3))
    with torch.no_grad():
        a = model.sdf_and_normals(*args)
        b = loaded.model.sdf_and_normals(*args)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])


def test_old_checkpoints_with_canonical_bounds_still_load(tmp_path) -> None:
    """``info.canonical_bounds`` is no longer written, and ignored where an older file has it."""
    _, path, info = _saved(tmp_path, ModelConfig())
    payload = torch.load(path, weights_only=True)
    assert "canonical_bounds" not in payload["info"]
    payload["info"]["canonical_bounds"] = [[-1.0, -1.2, -0.3], [1.0, 0.6, 0.3]]
    torch.save(payload, tmp_path / "old.pt")
    assert load_checkpoint(tmp_path / "old.pt").info == info


def test_bad_files_fail_with_one_line(tmp_path) -> None:
    _, path, _ = _saved(tmp_path, ModelConfig())
    truncated = tmp_path / "t.pt"
    truncated.write_bytes(path.read_bytes()[:2000])
    foreign = tmp_path / "f.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    text = tmp_path / "x.pt"
    text.write_text("hello")
    for bad, message in (
        (tmp_path / "missing.pt", "not found"),
        (truncated, "not a readable checkpoint"),
        (foreign, "not an ngif checkpoint"),
        (text, "not a readable checkpoint"),
    ):
        with pytest.raises(CheckpointError) as err:
            load_checkpoint(bad)
        assert message in str(err.value) and "\n" not in str(err.value)


def test_config_of_another_version_is_named_not_called_damaged(tmp_path) -> None:
    _, path, _ = _saved(tmp_path, ModelConfig())
    payload = torch.load(path, weights_only=True)
    payload["config"]["model"]["part_bone_scale"] = 0.05  # a key this ngif does not know
    other = tmp_path / "other.pt"
    torch.save(payload, other)
    with pytest.raises(CheckpointError) as err:
        load_checkpoint(other)
    assert "does not fit this ngif" in str(err.value) and "part_bone_scale" in str(err.value)
