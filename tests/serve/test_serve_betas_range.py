"""``ngif.betas_range``: read from the file, and ``X-Ngif-Betas-Outside-Training`` on ``/animate`` and
``/animate/sequence`` for betas beyond it (none inside it, for requests without betas, or for files
from before the key)."""

from __future__ import annotations

from pathlib import Path

import onnx
import pytest
from fake_model import POSES, write_fake_model
from motions import arm_raise, json_motion
from serve_helpers import ServerProcess, animate, call, without_metadata

from ngif_serve.engine.betas_range import TOLERANCE
from ngif_serve.engine.model_file import ModelError, read_model

HEADER = "x-ngif-betas-outside-training"
SUBJECT = (1.5, -2.0) + (0.0,) * 8


def test_the_range_is_read_and_checked(tmp_path: Path) -> None:
    path = write_fake_model(tmp_path / "subject.onnx", default_betas=SUBJECT)
    info = read_model(path)[1]
    assert info.betas_range is not None and info.betas_range.low == info.betas_range.high == SUBJECT
    assert info.betas_outside_training(SUBJECT) == []
    near = [b + 0.9 * TOLERANCE for b in SUBJECT]
    assert info.betas_outside_training(near) == []
    far = [SUBJECT[0] - 2 * TOLERANCE, SUBJECT[1], 0.0, 3.0, *SUBJECT[4:]]
    assert info.betas_outside_training(far) == [0, 3]
    without_metadata(path, tmp_path / "old.onnx", "ngif.betas_range")
    old = read_model(tmp_path / "old.onnx")[1]
    assert old.betas_range is None and old.betas_outside_training(far) == []  # unknown: no claim
    model = onnx.load(str(path))
    for bad in ("[[0, 1]]", "[[1, 0]" + ", [0, 0]" * 9 + "]", "[[0, NaN]" + ", [0, 0]" * 9 + "]"):
        next(p for p in model.metadata_props if p.key == "ngif.betas_range").value = bad
        onnx.save(model, str(tmp_path / "bad.onnx"))
        with pytest.raises(ModelError, match="betas_range"):
            read_model(tmp_path / "bad.onnx")


@pytest.mark.parametrize(
    ("fields", "outside"),
    [
        ({}, None),  # the subject's betas
        ({"betas": [0.0] * 10}, None),
        ({"betas": [0.0, 0.0, TOLERANCE / 2]}, None),
        ({"betas": [0.5]}, "0"),
        ({"betas": [0.0, -1.0, 0.0, 2.0]}, "1,3"),
    ],
)
def test_animate_says_which_betas_lie_outside_training(
    server: ServerProcess, fields: dict, outside: str | None
) -> None:
    reply = animate(server.port, POSES["a_pose"], resolution=48, **fields)
    assert reply.status == 200, reply.body[:300]
    assert reply.headers.get(HEADER) == outside


@pytest.mark.parametrize(("extra", "outside"), [({}, None), ({"betas": [0.0, 0.0, 0.8]}, "2")])
def test_a_sequence_says_which_betas_lie_outside_training(
    server: ServerProcess, extra: dict, outside: str | None
) -> None:
    body = json_motion(arm_raise(2), 10, **extra)
    reply = call(
        server.port, "POST", "/animate/sequence?resolution=36", body, {"Content-Type": "application/json"}
    )
    assert reply.status == 200, reply.body[:300]
    assert reply.headers.get(HEADER) == outside


def test_a_file_without_the_range_gets_no_header(fake_model: Path, tmp_path: Path) -> None:
    old = tmp_path / "old.onnx"
    without_metadata(fake_model, old, "ngif.betas_range")
    proc = ServerProcess(tmp_path, "--model", str(old))
    try:
        reply = animate(proc.port, POSES["a_pose"], resolution=48, betas=[2.0, -2.0])
    finally:
        proc.stop()
    assert reply.status == 200 and HEADER not in reply.headers
