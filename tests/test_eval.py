"""Ablation configs and `ngif-eval` on tiny trained models (its mesher: tests/test_eval_serve_mesh.py)."""

import csv
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
from smoke_run import smoke_config

from ngif_train.data.layout import SubjectDir, read_mesh
from ngif_train.evaluation.cli import main
from ngif_train.evaluation.evaluate import EvalSettings
from ngif_train.evaluation.metrics import evaluate_meshes, point_to_mesh_distance
from ngif_train.training.ablations import ABLATIONS, ablation_config, variant
from ngif_train.training.config import RunConfig
from ngif_train.training.trainer import open_run

pytestmark = pytest.mark.slow  # trains and evaluates models


@pytest.fixture(scope="module")
def trained(tiny_subject: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Smoke-trained full model and ablation (a) on the tiny subject."""
    root = tmp_path_factory.mktemp("runs")
    config = smoke_config(steps=(20, 150, 60, 20))
    return {
        name: open_run(ablation_config(config, name), tiny_subject, root / name, resume=False).run(
            progress=False
        )
        for name in ("full", "nearest_weights")
    }


def test_ablation_configs_switch_networks_off_and_keep_sdf_steps() -> None:
    base = RunConfig()
    sdf_steps = sum(s.steps for s in base.train.stages if "sdf" in s.train)
    for name in ABLATIONS:
        config = ablation_config(base, name)
        assert variant(config.model) == name
        assert sum(s.steps for s in config.train.stages if "sdf" in s.train) == sdf_steps
    a = ablation_config(base, "nearest_weights")
    assert a.model.skinning is None and a.model.displacement is None and a.model.normals is None
    assert all(s.train == ("sdf",) for s in a.train.stages)
    b = ablation_config(base, "no_displacement")
    assert b.model.skinning is not None and b.model.displacement is None
    assert b.train.stages[0].train == ("skinning",)


def test_eval_cli_writes_tables_meshes_and_renders(
    tiny_subject: Path, trained, tmp_path: Path, capsys
) -> None:
    out = tmp_path / "eval"
    args = [
        "--data",
        str(tiny_subject),
        "--out",
        str(out),
        "--resolution",
        "32",
        "--render",
        "1",
        "--no-progress",
    ]
    args += ["--model", str(trained["full"]), "--model", f"a={trained['nearest_weights']}"]
    assert main(args) == 0
    report = (out / "results.md").read_text()
    assert "## (c) full model" in report and "## a" in report and "## Comparison" in report
    assert "| test_walk | 2 |" in report
    with open(out / "full" / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["frame"] for r in rows] == ["test_walk_000", "test_walk_001"]
    # the table scores the mesh it wrote, against that frame's scan, with the default settings
    settings = EvalSettings()
    rescored = evaluate_meshes(
        read_mesh(out / "full" / "meshes" / "test_walk_001.ply"),
        SubjectDir(tiny_subject).read_scan("test_walk_001"),
        n_surface=settings.n_surface,
        n_volume=settings.n_volume,
        fscore_threshold=settings.fscore_threshold,
        seed=settings.seed,
    )
    for name, value in asdict(rescored).items():
        assert float(rows[1][name]) == pytest.approx(value, rel=1e-5), name
    assert (out / "full" / "meshes" / "test_walk_000.ply").is_file()
    assert (out / "a" / "meshes" / "test_walk_001.ply").is_file()
    assert len(list((out / "renders").glob("*.png"))) == 1
    assert "P2S (mm)" in capsys.readouterr().out and "| Ghost (%) | Ghost parts |" in report


def test_eval_cli_bad_inputs(tiny_subject: Path, tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    assert main(["--data", str(tiny_subject), "--out", str(tmp_path / "e"), "--model", str(bad)]) != 0
    err = capsys.readouterr().err.strip()
    assert "not a readable checkpoint" in err and len(err.splitlines()) == 1


def test_poses_file_meshing(tiny_subject: Path, trained, tmp_path: Path) -> None:
    poses = tmp_path / "moves.npz"
    np.savez(poses, poses=np.zeros((2, 72)), trans=np.zeros((2, 3)))
    out = tmp_path / "p"
    args = [
        "--data",
        str(tiny_subject),
        "--out",
        str(out),
        "--model",
        str(trained["full"]),
        "--poses",
        str(poses),
    ]
    assert main([*args, "--resolution", "32", "--no-progress"]) == 0
    assert sorted(p.name for p in (out / "full" / "poses").iterdir()) == ["moves_0000.ply", "moves_0001.ply"]


def test_ceiling_meshes_the_scan_itself(tiny_subject: Path, trained, tmp_path: Path, capsys) -> None:
    out = tmp_path / "eval"
    args = ["--data", str(tiny_subject), "--out", str(out), "--resolution", "48", "--render", "0"]
    assert main([*args, "--no-progress", "--model", str(trained["full"]), "--ceiling"]) == 0
    report = (out / "results.md").read_text()
    assert "## ceiling: the scan meshed at 48³" in report
    scores = {}
    for name in ("full", "ceiling"):
        with open(out / name / "metrics.csv", newline="") as f:
            scores[name] = list(csv.DictReader(f))
    for model, ceiling in zip(scores["full"], scores["ceiling"], strict=True):
        assert float(ceiling["p2s_mm"]) < float(model["p2s_mm"])
        frame = ceiling["frame"]
        mesh = read_mesh(out / "ceiling" / "meshes" / f"{frame}.ply")
        gap = point_to_mesh_distance(mesh.vertices, SubjectDir(tiny_subject).read_scan(frame))
        voxel = float(np.ptp(mesh.vertices, axis=0).max()) / 48
        # marching cubes on the exact distance: on the scan, but for corners and parts thinner than a cell
        assert gap.mean() < 0.05 * voxel and gap.max() < 0.75 * voxel, (frame, gap.mean() / voxel)
    poses = tmp_path / "moves.npz"
    np.savez(poses, poses=np.zeros((1, 72)), trans=np.zeros((1, 3)))
    capsys.readouterr()
    assert main([*args, "--model", str(trained["full"]), "--ceiling", "--poses", str(poses)]) != 0
    assert "does not go with --poses" in capsys.readouterr().err
    assert main([*args, "--model", f"ceiling={trained['full']}"]) != 0
    err = capsys.readouterr().err.strip()
    assert "is --ceiling's" in err and len(err.splitlines()) == 1
