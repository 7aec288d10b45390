"""The shape set for a multi-shape model: which shapes, which frames, the manifest, the CLI."""

import sys
from pathlib import Path

import numpy as np
import pytest

from ngif_train.body.mannequin import load_mannequin
from ngif_train.data import cli, synthesize
from ngif_train.data.shape_set import (
    MANIFEST,
    ShapeFrames,
    default_shapes,
    read_manifest,
    shape_frames,
    training_dirs,
    write_manifest,
)
from ngif_train.errors import DataError
from ngif_train.synth.motions import MOTIONS, TEST_MOTIONS, TRAIN_MOTIONS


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


def test_training_frames_are_dealt_once_and_every_shape_sees_every_family(monkeypatch) -> None:
    def still(name: str, *_args) -> tuple[np.ndarray, np.ndarray]:  # the frame count, without FK
        return np.zeros((MOTIONS[name].frames, 72)), np.zeros((MOTIONS[name].frames, 3))

    monkeypatch.setattr(synthesize, "motion_frames", still)
    frame_params = synthesize.frame_params
    shapes = default_shapes()
    plan = shape_frames(shapes)
    body = load_mannequin(None)
    library, _ = frame_params(TRAIN_MOTIONS, None, body)
    dealt = {
        s.name: frame_params(plan[s.name].motions, None, body, plan[s.name].share)
        for s in shapes
        if s.role == "train"
    }
    ids = [f for params, _ in dealt.values() for f in params.frame_ids]
    assert sorted(ids) == sorted(library.frame_ids)
    sizes = [len(params) for params, _ in dealt.values()]
    assert max(sizes) - min(sizes) <= 1
    families = {MOTIONS[m].family for m in TRAIN_MOTIONS}
    for params, split in dealt.values():
        assert {MOTIONS[m].family for m in split.train} == families
        assert set(split.train) == set(params.motions)
        assert not split.test and not split.ood
    assert all(plan[s.name] == ShapeFrames(TEST_MOTIONS, None) for s in shapes if s.role != "train")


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
