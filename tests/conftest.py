"""Shared fixtures: a tiny synthetic subject, built once per test session."""

from pathlib import Path

import pytest

from ngif_train.data.prepare import SampleCounts, prepare_subject
from ngif_train.data.synthesize import synthesize_subject

TINY_MOTIONS = ("walk_00", "test_walk")  # one training and one held-out motion
TINY_COUNTS = SampleCounts(surface=2000, near=4000, body=1000)


@pytest.fixture(scope="session")
def tiny_counts() -> SampleCounts:
    """The sample counts of `tiny_subject`."""
    return TINY_COUNTS


@pytest.fixture(scope="session")
def tiny_subject(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A prepared subject: 2 motions × 2 frames of the dressed mannequin, small sample counts."""
    root = tmp_path_factory.mktemp("subject") / "tiny"
    synthesize_subject(root, motions=TINY_MOTIONS, frames_per_motion=2, workers=1, progress=False)
    prepare_subject(root, counts=TINY_COUNTS, workers=1, progress=False)
    return root
