"""Which frames a run trains on: the data's training motions but those its config leaves out."""

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from smoke_run import smoke_config

from ngif_train.data.layout import SubjectDir
from ngif_train.data.samples import FrameSamples
from ngif_train.errors import DataError
from ngif_train.model.config import ConfigError
from ngif_train.training import dataset
from ngif_train.training.config import check_config
from ngif_train.training.dataset import TrainingData
from ngif_train.training.diffused_weights import DiffusedBody
from ngif_train.training.nearest_weights import NearestBody
from ngif_train.training.trainer import open_run


@pytest.fixture()
def two_motions(tiny_subject: Path, tmp_path: Path) -> Path:
    """The tiny subject with its two training frames relabelled as two motions, walk_a and walk_b."""
    root = tmp_path / "two"
    shutil.copytree(tiny_subject, root)
    subject = SubjectDir(root)
    params, split = subject.read_params(), subject.read_split()
    (first, second) = subject.frames("train")
    relabel = {first: "walk_a", second: "walk_b"}
    motions = tuple(relabel.get(f, m) for f, m in zip(params.frame_ids, params.motions, strict=True))
    subject.write_params(replace(params, motions=motions))
    subject.write_split(replace(split, train=("walk_a", "walk_b")))
    return root


def _load(root: Path, exclude: tuple[str, ...]) -> TrainingData:
    config = smoke_config()
    train = replace(config.train, frames_per_step=1, exclude_motions=exclude)
    return TrainingData.load(root, replace(config, train=train))


def test_excluded_motions_are_not_trained_on(two_motions: Path) -> None:
    subject = SubjectDir(two_motions)
    first, second = subject.frames("train")
    assert _load(two_motions, ()).frame_ids == (first, second)
    assert _load(two_motions, ("walk_b",)).frame_ids == (first,)
    assert _load(two_motions, ("walk_a",)).frame_ids == (second,)


def test_excluding_what_is_not_a_training_motion_fails(two_motions: Path) -> None:
    with pytest.raises(DataError, match="'test_walk' is not a training motion"):
        _load(two_motions, ("test_walk",))
    with pytest.raises(DataError, match="no frames"):
        _load(two_motions, ("walk_a", "walk_b"))


def test_refused_data_leaves_no_run_directory(two_motions: Path, tmp_path: Path) -> None:
    config = smoke_config()
    config = replace(config, train=replace(config.train, exclude_motions=("walk_a", "walk_b")))
    run_dir = tmp_path / "run"
    with pytest.raises(DataError, match="no frames"):
        open_run(config, two_motions, run_dir, resume=False)
    assert not run_dir.exists()


def test_box_samples_drawn_on_two_processes_are_the_ones_drawn_in_one(
    tiny_subject: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The box samples (points uniform in each frame's box, the scan's SDF and normals there) are
    the same, bit for bit and in order, whether their distances run here or on worker processes."""
    monkeypatch.setattr(dataset, "POOL_FRAMES", 2)  # the tiny subject's two frames use the pool
    config = smoke_config()
    config = replace(config, train=replace(config.train, frames_per_step=1))
    here, pool = (TrainingData.load(tiny_subject, config, workers=w).sets["box"] for w in (1, 2))
    assert here.count == config.train.box_samples and set(here.arrays) == set(pool.arrays)
    for name, values in here.arrays.items():
        assert torch.equal(values, pool.arrays[name]), name
    assert float(here.arrays["sdf"].abs().max()) > 0.0


@pytest.mark.parametrize(("targets", "lookup"), [("nearest", NearestBody), ("diffused", DiffusedBody)])
def test_garment_unposing_adds_scan_points_with_body_weights(
    tiny_subject: Path, targets: str, lookup: type[NearestBody] | type[DiffusedBody]
) -> None:
    """With `train.garment_unposing` each frame's body set holds its body points, then as many of
    its scan-surface points, each with the weights of the posed body vertex nearest to it or the
    diffused body weights there (`train.garment_weights`)."""
    config = smoke_config()
    train = replace(config.train, frames_per_step=1)
    plain = TrainingData.load(tiny_subject, replace(config, train=train)).sets["body"]
    garment_train = replace(train, garment_unposing=True, garment_weights=targets)
    data = TrainingData.load(tiny_subject, replace(config, train=garment_train))
    body = data.sets["body"]
    k = plain.count
    assert body.count == 2 * k
    assert torch.equal(body.arrays["points"][:, :k], plain.arrays["points"])
    assert torch.equal(body.arrays["weights"][:, :k], plain.arrays["weights"])
    subject = SubjectDir(tiny_subject)
    for i, frame_id in enumerate(data.frame_ids):
        samples = FrameSamples.load(subject.sample_path(frame_id))
        garment = samples.surface_points[:k]
        expected = lookup(subject.read_body(), samples.pose, samples.transl).weights(garment)
        assert torch.equal(body.arrays["points"][i, k:], torch.from_numpy(garment))
        assert torch.equal(body.arrays["weights"][i, k:], torch.from_numpy(expected))
    assert not torch.equal(body.arrays["weights"][:, k:], body.arrays["weights"][:, :k])


def test_garment_reach_keeps_scan_points_near_the_body(tiny_subject: Path) -> None:
    """With `train.garment_reach` the garment half of the body set holds only scan-surface points
    that close to the posed body (repeated to the count), with their nearest vertex's weights."""
    config = smoke_config()
    subject = SubjectDir(tiny_subject)
    first = FrameSamples.load(subject.sample_path(subject.frames("train")[0]))
    nearest = NearestBody(subject.read_body(), first.pose, first.transl)
    reach = float(np.median(nearest.query(first.surface_points)[0]))
    train = replace(config.train, frames_per_step=1, garment_unposing=True, garment_reach=reach)
    data = TrainingData.load(tiny_subject, replace(config, train=train))
    body = data.sets["body"]
    k = body.count // 2
    for i, frame_id in enumerate(data.frame_ids):
        samples = FrameSamples.load(subject.sample_path(frame_id))
        posed = NearestBody(subject.read_body(), samples.pose, samples.transl)
        garment = body.arrays["points"][i, k:].numpy()
        assert posed.query(garment)[0].max() <= reach
        assert np.array_equal(body.arrays["weights"][i, k:].numpy(), posed.weights(garment))
        near = samples.surface_points[posed.query(samples.surface_points)[0] <= reach]
        assert 0 < len(near) < len(samples.surface_points)
        assert np.array_equal(garment, np.resize(near, garment.shape))


def test_garment_weights_must_name_a_target() -> None:
    """An unknown `train.garment_weights` is a config error, before any data is read."""
    config = smoke_config()
    bad = replace(config, train=replace(config.train, garment_unposing=True, garment_weights="closest"))
    with pytest.raises(ConfigError, match="garment_weights"):
        check_config(bad)
