"""Verified weights: a model whose graph differs from the one exported (digest) or whose outputs at
the reference inputs differ (reference) stays live and not ready, with the reason; a model without
those keys (exported before them) is served unverified."""

from __future__ import annotations

from pathlib import Path

from fake_model import POSES
from serve_helpers import ServerProcess, animate, call, flip_weight_bytes, readiness, without_metadata

from ngif_serve.engine.integrity import DIGEST_KEY, REFERENCE_KEY


def serve(model: Path, tmp_path: Path) -> tuple[ServerProcess, dict]:
    srv = ServerProcess(tmp_path, "--model", str(model), wait_ready=False)
    reply = readiness(srv)
    return srv, {"status": reply.status, **reply.json()}


def test_flipped_weight_bytes_fail_the_digest(fake_model: Path, tmp_path: Path) -> None:
    bad = tmp_path / "flipped.onnx"
    flip_weight_bytes(fake_model, bad)
    srv, ready = serve(bad, tmp_path)
    try:
        assert ready["status"] == 503 and ready["ready"] is False
        assert DIGEST_KEY in ready["reason"] and "flipped.onnx" in ready["reason"]
        assert str(tmp_path) not in ready["reason"]
        assert call(srv.port, "GET", "/v2/health/live").status == 200
        assert animate(srv.port, POSES["t_pose"], resolution=32).json()["error"]["code"] == "not_ready"
    finally:
        srv.stop()


def test_flipped_weight_bytes_fail_the_reference_outputs(fake_model: Path, tmp_path: Path) -> None:
    """Without the digest (stripped with the corruption), the reference outputs still catch it."""
    flipped, bad = tmp_path / "flipped.onnx", tmp_path / "no-digest.onnx"
    flip_weight_bytes(fake_model, flipped)
    without_metadata(flipped, bad, DIGEST_KEY)
    srv, ready = serve(bad, tmp_path)
    try:
        assert ready["status"] == 503
        assert "outputs at the reference inputs differ" in ready["reason"] and "sdf" in ready["reason"]
    finally:
        srv.stop()


def test_a_model_without_the_keys_is_served_unverified(fake_model: Path, tmp_path: Path) -> None:
    old = tmp_path / "old.onnx"
    without_metadata(fake_model, old, DIGEST_KEY, REFERENCE_KEY)
    srv, ready = serve(old, tmp_path)
    try:
        assert ready["status"] == 200
    finally:
        srv.stop()


def test_an_untouched_model_is_verified_and_ready(server: ServerProcess) -> None:
    meta = call(server.port, "GET", "/v2/models/ngif").json()["parameters"]["metadata"]
    assert len(meta[DIGEST_KEY]) == 64 and len(meta[REFERENCE_KEY]["sdf"]) == 27
    assert call(server.port, "GET", "/v2/health/ready").status == 200
