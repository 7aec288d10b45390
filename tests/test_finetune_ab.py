"""scripts/finetune_ab.py: variants of a trained model's stage 3 from the same weights and seed."""

import subprocess
import sys
from pathlib import Path

import pytest
import torch
from smoke_run import smoke_config

from ngif_train.model.checkpoint import load_checkpoint
from ngif_train.training.trainer import open_run

pytestmark = pytest.mark.slow  # trains a model

SCRIPT = Path(__file__).parents[1] / "scripts" / "finetune_ab.py"
STAGE_3 = ("sdf_net.", "displacement.")  # the parameters of f_CSDF and f_def


def _finetune(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)


def test_variants_continue_f_csdf_and_f_def_from_the_same_weights(tiny_subject: Path, tmp_path: Path) -> None:
    base_path = open_run(smoke_config(steps=(5, 10, 10, 5)), tiny_subject, tmp_path / "base", False).run(
        progress=False
    )
    out = tmp_path / "ft"
    common = [str(base_path), "--data", str(tiny_subject), "--out", str(out), "--steps", "10"]
    variants = ["ctrl={}", 'far={"sdf_falloff": 0.02}', 'lite={"losses": {"displacement": 0.5}}']
    done = _finetune(*common, *(arg for v in variants for arg in ("--variant", v)))
    assert done.returncode == 0, done.stderr
    base = dict(load_checkpoint(base_path).model.named_parameters())
    ctrl, far = (load_checkpoint(out / name / "model.pt") for name in ("ctrl", "far"))
    assert ctrl.config["train"]["stages"][0]["sdf_falloff"] is None
    assert far.config["train"]["stages"][0]["sdf_falloff"] == 0.02
    assert [s["name"] for s in far.config["train"]["stages"]] == ["finetune"]
    lite = load_checkpoint(out / "lite" / "model.pt").config["train"]["stages"][0]["losses"]
    assert (lite["sdf"], lite["displacement"]) == (1.0, 0.5)
    tuned = [dict(c.model.named_parameters()) for c in (ctrl, far)]
    for params in tuned:
        for key, value in params.items():
            assert torch.equal(value, base[key]) != key.startswith(STAGE_3), key  # only f_CSDF and f_def move
    differ = [k for k in base if not torch.equal(tuned[0][k], tuned[1][k])]
    assert differ and all(k.startswith(STAGE_3) for k in differ)
    again = _finetune(*common, "--variant", "ctrl={}")  # nothing is overwritten
    assert again.returncode == 2 and "already holds a model" in again.stderr
    bad = _finetune(*common, "--variant", "x=[1]")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1
