"""Tiny real training runs on the tiny subject: the loss falls, logs and checkpoints are written,
seeds reproduce, a killed run resumes to the uninterrupted result, bad input fails in one line."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest
import torch
from smoke_run import smoke_config

from ngif_train.model.checkpoint import load_checkpoint
from ngif_train.training import trainer as trainer_module
from ngif_train.training.cli import main
from ngif_train.training.trainer import open_run

pytestmark = pytest.mark.slow  # each test trains a model


def _train(subject: Path, out: Path, config=None) -> Path:
    return open_run(config or smoke_config(), subject, out, resume=False).run(progress=False)


def _rows(run: Path) -> list[dict[str, str]]:
    with open(run / "loss.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_tiny_run_learns_and_writes_everything(tiny_subject: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    model_path = _train(tiny_subject, run)
    rows = _rows(run)
    config = smoke_config()
    assert int(rows[-1]["step"]) == config.train.total_steps
    sdf = [float(r["sdf"]) for r in rows if r["stage"] in ("sdf", "displacement")]
    assert sdf[-1] < 0.5 * sdf[0]
    # f_w starts from the skinning prior: body points un-pose to within a few cm from the start
    unposing = [float(r["unposing"]) for r in rows if r["stage"] == "skinning"]
    assert max(unposing) < 0.03
    assert (run / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((run / "config.json").read_text())["train"]["seed"] == 0
    final = load_checkpoint(model_path)
    assert final.training is None
    assert load_checkpoint(run / "checkpoint.pt").training["step"] == config.train.total_steps
    info = final.info
    assert 0.05 < info.bounds_margin < 1.0
    assert info.provenance["steps"] == config.train.total_steps
    assert info.provenance["train_motions"] == ["walk_00"]


def test_same_seed_gives_the_same_model(tiny_subject: Path, tmp_path: Path) -> None:
    config = smoke_config(steps=(5, 10, 10, 5))
    a = load_checkpoint(_train(tiny_subject, tmp_path / "a", config)).model.state_dict()
    b = load_checkpoint(_train(tiny_subject, tmp_path / "b", config)).model.state_dict()
    c_config = replace(config, train=replace(config.train, seed=1))
    c = load_checkpoint(_train(tiny_subject, tmp_path / "c", c_config)).model.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "ngif_train.training.cli", "--no-progress", *args]


def test_resume_after_kill_equals_uninterrupted_run(tiny_subject: Path, tmp_path: Path) -> None:
    config = smoke_config(steps=(20, 120, 80, 20), checkpoint_every=20)
    config_path = tmp_path / "config.json"
    config_path.write_text(config.to_json())
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    subprocess.run(
        _cli("--data", str(tiny_subject), "--out", str(whole), "--config", str(config_path)), check=True
    )
    proc = subprocess.Popen(
        _cli("--data", str(tiny_subject), "--out", str(killed), "--config", str(config_path))
    )
    deadline = time.monotonic() + 120
    while not (killed / "checkpoint.pt").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    step = load_checkpoint(killed / "checkpoint.pt").training["step"]
    assert step < config.train.total_steps, "the run finished before it could be killed"
    subprocess.run(_cli("--data", str(tiny_subject), "--out", str(killed), "--resume"), check=True)
    a = load_checkpoint(whole / "model.pt").model.state_dict()
    b = load_checkpoint(killed / "model.pt").model.state_dict()
    assert max(float((a[k] - b[k]).abs().max()) for k in a) < 1e-5
    assert [r["step"] for r in _rows(whole)] == [r["step"] for r in _rows(killed)]


def _fails(capsys: pytest.CaptureFixture, args: list[str], message: str) -> None:
    assert main(args) != 0
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err


def test_bad_inputs_fail_with_one_line(tiny_subject: Path, tmp_path: Path, capsys, monkeypatch) -> None:
    small = tmp_path / "small.json"
    small.write_text(smoke_config(steps=(2, 2, 2, 2)).to_json())
    base = ["--no-progress", "--config", str(small)]
    _fails(capsys, [*base, "--data", str(tmp_path / "nowhere"), "--out", str(tmp_path / "r0")], "not found")
    bare = tmp_path / "bare"
    shutil.copytree(tiny_subject, bare, ignore=shutil.ignore_patterns("samples"))
    _fails(capsys, [*base, "--data", str(bare), "--out", str(tmp_path / "r1")], "run `ngif-data prepare")
    greedy = tmp_path / "greedy.json"
    raw = json.loads(small.read_text())
    raw["train"]["points_per_frame"] = 10**6
    greedy.write_text(json.dumps(raw))
    _fails(
        capsys,
        ["--config", str(greedy), "--data", str(tiny_subject), "--out", str(tmp_path / "r2")],
        "train.points_per_frame",
    )
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    _fails(
        capsys,
        ["--config", str(broken), "--data", str(tiny_subject), "--out", str(tmp_path / "r3")],
        "not a readable JSON config",
    )

    def nan_losses(*args, **kwargs):
        return {"unposing": torch.tensor(float("nan"), requires_grad=True)}

    monkeypatch.setattr(trainer_module, "step_losses", nan_losses)
    _fails(
        capsys,
        [*base, "--data", str(tiny_subject), "--out", str(tmp_path / "r4")],
        "loss is not finite at step 1",
    )
    monkeypatch.undo()
    assert main([*base, "--data", str(tiny_subject), "--out", str(tmp_path / "r5")]) == 0
    capsys.readouterr()
    _fails(capsys, [*base, "--data", str(tiny_subject), "--out", str(tmp_path / "r5")], "already holds a run")
    other = tmp_path / "other.json"
    other.write_text(smoke_config(steps=(3, 2, 2, 2)).to_json())
    _fails(
        capsys,
        ["--config", str(other), "--data", str(tiny_subject), "--out", str(tmp_path / "r5"), "--resume"],
        "differs from the config of the run",
    )
