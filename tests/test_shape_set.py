"""The shape set for a multi-shape model: which shapes, which motions, the manifest, the CLI."""

import sys
from pathlib import Path

import numpy as np
import pytest

from ngif_train.data import cli
from ngif_train.data.shape_set import (
    MANIFEST,
    default_shapes,
    read_manifest,
    shape_motions,
    training_dirs,
    write_manifest,
)
from ngif_train.errors import DataError
from ngif_train.synth.motions import TEST_MOTIONS, TRAIN_MOTIONS


def _betas(role: str) -> np.ndarray:
    return np.array([s.betas for s in default_shapes() if s.role == role])


def test_training_shapes_span_two_sigma_on_the_first_three_components() -> None:
    train = _betas("train")
    assert len(train) >= 9
    assert np.array_equal(train[:, :3].min(0), [-2, -2, -2])
    assert np.array_equal(train[:, :3].max(0), [2, 2, 2])
    assert not train[:, 3:].any()
    for k in range(3):  # each component alone at ±2, and the mean shape
        for sign in (1, -1):
            alone = np.zeros(10)
            alone[k] = 2 * sign
            assert (train == alone).all(1).any()
    assert (train == 0).all(1).any()
    assert len({tuple(b) for b in train}) == len(train)


def test_test_shapes_are_new_and_beyond_shapes_lie_at_three_sigma() -> None:
    train = {tuple(b) for b in _betas("train")}
    inside, beyond = _betas("test"), _betas("beyond")
    assert len(inside) and len(beyond)
    assert not ({tuple(b) for b in inside} | {tuple(b) for b in beyond}) & train
    assert np.abs(inside).max() <= 2
    assert np.array_equal(np.abs(beyond).max(1), np.full(len(beyond), 3.0))
    assert {tuple(np.sign(b[:3])) for b in beyond} >= {(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, 0, -1)}
    assert len({s.name for s in default_shapes()}) == len(default_shapes())


def test_training_motions_are_dealt_once_and_test_shapes_hold_the_held_out_ones() -> None:
    shapes = default_shapes()
    motions = shape_motions(shapes)
    dealt = [m for s in shapes if s.role == "train" for m in motions[s.name]]
    assert sorted(dealt) == sorted(TRAIN_MOTIONS)
    assert all(motions[s.name] == TEST_MOTIONS for s in shapes if s.role != "train")
    sizes = [len(motions[s.name]) for s in shapes if s.role == "train"]
    assert max(sizes) - min(sizes) <= 1


def test_manifest_round_trip_and_the_training_directories(tmp_path: Path) -> None:
    shapes = default_shapes()
    write_manifest(tmp_path, shapes, "none")
    assert read_manifest(tmp_path) == shapes
    assert "-0.0" not in (tmp_path / MANIFEST).read_text()
    train = [tmp_path / s.name for s in shapes if s.role == "train"]
    subject = tmp_path / "elsewhere"
    assert training_dirs([tmp_path]) == tuple(train)
    assert training_dirs([tmp_path / MANIFEST, subject]) == (*train, subject)
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    with pytest.raises(DataError, match="not a shape-set manifest"):
        training_dirs([tmp_path / "bad.json"])


def test_bad_build_shapes_input_fails_with_one_line(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setattr(sys, "argv", ["ngif-data", "build-shapes", "--out", str(tmp_path), "--frames", "0"])
    with pytest.raises(SystemExit) as exit_info:
        cli.main()
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err == "ngif-data: error: --frames and --test-frames must be at least 1"
    assert not (tmp_path / MANIFEST).exists()
