"""The bundled multi-shape model (``shapes.onnx``): its betas change the body, and a request says
when they leave the range it was trained on."""

from __future__ import annotations

import math
from collections.abc import Iterator
from functools import cache

import numpy as np
import pytest
from bundled import EXPORTS
from fake_model import POSES
from serve_helpers import ServerProcess, animate

from ngif_serve.engine.model_file import read_model
from ngif_serve.engine.pipeline import Meshing
from ngif_serve.engine.runtime import Body, ModelRuntime
from ngif_serve.engine.timing import Deadline, StageTimer

SHAPES = EXPORTS["none"]
HEADER = "x-ngif-betas-outside-training"
TRAINED = 2.0  # the training shapes reach ±2σ on β1…β3 (ngif_train.data.shape_set)


@cache
def _runtime() -> ModelRuntime:
    model, info = read_model(SHAPES)
    return ModelRuntime(model, info, threads=2, chunk_points=4096)


def _height(betas: list[float]) -> float:
    body = Body.of(POSES["a_pose"], betas, [0.0] * 3)
    surface, _ = Meshing(96).surface(_runtime(), body, "mesh", Deadline(math.inf), StageTimer())
    return float(np.ptp(surface.mesh.vertices[:, 1]))


def test_its_betas_range_is_the_training_shapes() -> None:
    betas_range = _runtime().info.betas_range
    assert betas_range is not None
    assert betas_range.low == (-TRAINED,) * 3 + (0.0,) * 7
    assert betas_range.high == (TRAINED,) * 3 + (0.0,) * 7


def test_the_betas_change_the_body() -> None:
    """β1 is the mannequin's size: from −2σ to +2σ it grows by 40 cm (1.52 → 1.92 m standing)."""
    low, mean, high = (_height([b] + [0.0] * 9) for b in (-TRAINED, 0.0, TRAINED))
    assert low < mean < high or low > mean > high, (low, mean, high)
    assert abs(high - low) > 0.25, (low, mean, high)


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    srv = ServerProcess(tmp_path_factory.mktemp("shapes"), "--model", str(SHAPES))
    yield srv
    srv.stop()


@pytest.mark.parametrize(
    ("betas", "outside"),
    [([1.0, 1.0, -1.0], None), ([0.0, 0.0, -TRAINED], None), ([3.0], "0"), ([0.0, 0.0, 0.0, 0.5], "3")],
)
def test_the_server_says_which_betas_lie_outside_training(
    server: ServerProcess, betas: list[float], outside: str | None
) -> None:
    reply = animate(server.port, POSES["a_pose"], resolution=48, betas=betas)
    assert reply.status == 200, reply.body[:300]
    assert reply.headers.get(HEADER) == outside
