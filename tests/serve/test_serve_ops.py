"""Liveness/readiness with good and broken models, the CLI, and the no-torch guarantee."""

from __future__ import annotations

import socket
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import onnx
import pytest
from fake_model import build_fake_model
from serve_helpers import HOST, REPO, ServerProcess, call

from ngif_serve.api.settings import Settings
from ngif_serve.cli import build_parser


def test_live_and_ready(server: ServerProcess) -> None:
    assert call(server.port, "GET", "/v2/health/live").json() == {"live": True}
    assert call(server.port, "GET", "/v2/health/ready").json() == {"ready": True}


def test_routes_read_the_state_through_a_dependency_tests_can_override(fake_model: Path) -> None:
    """In process, without starting the app (so its own model never loads): a stand-in state given
    through ``app.dependency_overrides`` is the one the routes answer from."""
    from fastapi.testclient import TestClient

    from ngif_serve.api.app import create_app
    from ngif_serve.api.state import ServerState, server_state

    settings = Settings(model=fake_model)
    app = create_app(settings)
    client = TestClient(app)
    assert client.get("/v2/health/ready").json() == {"ready": False, "reason": "model loading"}
    stand_in = ServerState(settings)
    stand_in.draining = True
    app.dependency_overrides[server_state] = lambda: stand_in
    assert client.get("/v2/health/ready").json() == {"ready": False, "reason": "draining"}
    assert client.get("/v2/models/ngif").status_code == 503


def _contract_breaking(path: Path) -> Path:
    model = build_fake_model()
    model.graph.output.pop()  # drop "joints"
    onnx.save(model, str(path))
    return path


def _missing(path: Path) -> Path:
    return path


def _corrupt(path: Path) -> Path:
    path.write_bytes(b"\x12\x34garbage" * 50)
    return path


BROKEN = {
    "missing": (_missing, "cannot read model file"),
    "corrupt": (_corrupt, "not a valid ONNX model"),
    "contract": (_contract_breaking, "output 'joints' missing"),
}


@pytest.mark.parametrize("kind", sorted(BROKEN))
def test_broken_model_is_live_not_ready_with_one_clear_log_line(kind: str, tmp_path: Path) -> None:
    make, reason = BROKEN[kind]
    model = make(tmp_path / f"{kind}.onnx")
    srv = ServerProcess(tmp_path, "--model", str(model), wait_ready=False)
    try:
        srv.wait_for("/v2/health/ready", 503, 30)
        assert call(srv.port, "GET", "/v2/health/live").status == 200
        ready = call(srv.port, "GET", "/v2/health/ready").json()
        assert ready["ready"] is False and reason in ready["reason"]
        assert model.name in ready["reason"] and str(tmp_path) not in ready["reason"]  # no paths
        errors = [r for r in srv.log_records() if r["level"] == "ERROR"]
        assert len(errors) == 1 and reason in errors[0]["msg"] and str(model) in errors[0]["msg"]
        assert "ngif_model_ready 0.0" in call(srv.port, "GET", "/metrics").body.decode()
    finally:
        srv.stop()


# A value other than the default for each setting, as typed on the command line and as parsed.
FLAG_VALUES = {
    "model": ("m.onnx", Path("m.onnx")),
    "host": ("0.0.0.0", "0.0.0.0"),
    "port": ("0", 0),
    "max_inflight": ("3", 3),
    "max_queue": ("0", 0),
    "deadline_s": ("2.5", 2.5),
    "retry_after_s": ("7", 7),
    "max_body_bytes": ("100", 100),
    "max_frames": ("7", 7),
    "max_sequence_bytes": ("1000", 1000),
    "max_resolution": ("512", 512),
    "threads": ("997", 997),
    "chunk_points": ("4096", 4096),
    "band_lipschitz": ("3", 3.0),
    "fine_band_lipschitz": ("2", 2.0),
    "warmup_resolution": ("64", 64),
    "graceful_timeout_s": ("0.5", 0.5),
    "log_level": ("debug", "debug"),
    "max_faces": ("1000", 1000),
    "header_timeout_s": ("1.5", 1.5),
    "body_timeout_s": ("2.5", 2.5),
    "keep_alive_s": ("9", 9),
    "max_connections": ("64", 64),
    "drain_s": ("4.5", 4.5),
    "device": ("openvino", "openvino"),
}


def test_each_flag_sets_its_setting() -> None:
    assert set(FLAG_VALUES) == {f.name for f in fields(Settings)}, "give each new setting a case"
    argv = [arg for name, (text, _) in FLAG_VALUES.items() for arg in ("--" + name.replace("_", "-"), text)]
    settings = Settings(**vars(build_parser().parse_args(argv)))
    assert {name: getattr(settings, name) for name in FLAG_VALUES} == {
        name: value for name, (_, value) in FLAG_VALUES.items()
    }
    assert all(getattr(Settings(), name) != value for name, (_, value) in FLAG_VALUES.items())


def _serve_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ngif_serve", *args], cwd=REPO, capture_output=True, text=True, timeout=60
    )


def _assert_one_line_exit_2(out: subprocess.CompletedProcess, *words: str) -> None:
    lines = out.stderr.splitlines()
    assert out.returncode == 2 and len(lines) == 1, out.stderr
    assert lines[0].startswith("ngif-serve: error: ") and all(w in lines[0] for w in words), lines[0]


BAD_FLAGS = {
    "port_too_high": (["--port", "99999"], "--port"),
    "port_negative": (["--port", "-1"], "--port"),
    "port_text": (["--port", "http"], "--port"),
    "threads_zero": (["--threads", "0"], "--threads"),
    "deadline_nan": (["--deadline-s", "nan"], "--deadline-s"),
    "deadline_inf": (["--deadline-s", "inf"], "--deadline-s"),
    "resolution_above_schema": (["--max-resolution", "4096"], "--max-resolution"),
    "log_level": (["--log-level", "loud"], "--log-level"),
    "device": (["--device", "tpu"], "--device"),
    "unknown_flag": (["--colour", "red"], "--colour"),
    "host_not_local": (["--host", "192.0.2.1"], "192.0.2.1"),
    "host_malformed": (["--host", "1.2.3.4.5"], "1.2.3.4.5"),
}


@pytest.mark.parametrize("case", sorted(BAD_FLAGS))
def test_bad_flag_is_one_line_and_exit_2(case: str) -> None:
    args, word = BAD_FLAGS[case]
    _assert_one_line_exit_2(_serve_cli(*args), word)


def test_port_in_use_is_one_line_and_exit_2() -> None:
    with socket.socket() as taken:
        taken.bind((HOST, 0))
        taken.listen()
        port = str(taken.getsockname()[1])
        _assert_one_line_exit_2(_serve_cli("--host", HOST, "--port", port), port, "in use")


def test_imports_without_torch_or_ngif_train(fake_model: Path) -> None:
    """Every ngif_serve module imports, and an app is built, with torch, ngif_train and Ray
    unimportable."""
    code = f"""
import importlib, pkgutil, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "ngif_train", "ngif_export", "ray", "ngif_ray"):
            raise ImportError("blocked: " + name)
sys.meta_path.insert(0, Block())
import ngif_serve
for m in pkgutil.walk_packages(ngif_serve.__path__, "ngif_serve."):
    if m.name != "ngif_serve.__main__":
        importlib.import_module(m.name)
from pathlib import Path
from ngif_serve.api.app import create_app
from ngif_serve.cli import build_parser
from ngif_serve.api.settings import Settings
from ngif_serve.api.state import ServerState
state = ServerState(Settings(model=Path({str(fake_model)!r}), warmup_resolution=32))
state.load_model()
assert state.ready, state.reason()
create_app(Settings(model=Path({str(fake_model)!r})))
bad = sorted(n for n in sys.modules if n.split(".")[0] in ("torch", "ngif_train"))
assert not bad, bad
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
