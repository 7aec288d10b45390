"""Diffused body weights (the target of f_w off the body) against nearest-vertex weights."""

import numpy as np
import pytest

from ngif_train.body.mannequin import load_mannequin
from ngif_train.training.diffused_weights import DiffusedBody
from ngif_train.training.nearest_weights import NearestBody

LEFT_LEG, RIGHT_LEG = [1, 4, 7, 10], [2, 5, 8, 11]  # hip, knee, ankle, foot


@pytest.fixture(scope="module")
def knee_segment() -> tuple[object, np.ndarray]:
    """The rest body and 400 points on the straight line from the left knee to the right knee."""
    body = load_mannequin()
    joints = body.rest_joints()
    t = np.linspace(0.0, 1.0, 400)[:, None]
    return body, (1 - t) * joints[4] + t * joints[5]


def test_diffused_weights_are_convex_and_equal_body_weights_on_the_body() -> None:
    body = load_mannequin()
    rng = np.random.default_rng(0)
    vertices = body.vertices[rng.choice(len(body.vertices), 500, replace=False)]
    pose, transl = np.zeros(72), np.zeros(3)
    diffused = DiffusedBody(body, pose, transl).weights(vertices)
    assert diffused.min() >= 0.0
    np.testing.assert_allclose(diffused.sum(1), 1.0, atol=1e-5)
    nearest = NearestBody(body, pose, transl).weights(vertices)
    # On the body the kernel is a centimetre wide: the dominant joint is the body's own.
    agree = (diffused.argmax(1) == nearest.argmax(1)).mean()
    assert agree > 0.9, agree


def test_space_between_the_legs_blends_both_legs_smoothly(knee_segment) -> None:
    body, points = knee_segment
    pose, transl = np.zeros(72), np.zeros(3)
    diffused = DiffusedBody(body, pose, transl).weights(points)
    nearest = NearestBody(body, pose, transl).weights(points)
    middle = len(points) // 2
    assert diffused[middle, LEFT_LEG].sum() > 0.3 and diffused[middle, RIGHT_LEG].sum() > 0.3
    # In the gap (> 2 cm from both legs) nearest-vertex weights jump from one leg to the other;
    # diffused ones change gradually.
    gap, _ = NearestBody(body, pose, transl).tree.query(points)
    lo = hi = middle  # the stretch of the segment around its middle that is > 2 cm from the body
    while gap[lo - 1] > 0.02:
        lo -= 1
    while gap[hi + 1] > 0.02:
        hi += 1
    assert hi - lo > 40, "the knees' gap should be a long stretch of the segment"
    outside = np.arange(lo, hi + 1)
    steps = lambda w: np.abs(np.diff(w[outside], axis=0)).sum(1).max()  # noqa: E731
    assert steps(nearest) > 1.5
    assert steps(diffused) < 0.1, steps(diffused)
