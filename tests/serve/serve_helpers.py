"""Helpers for the server tests: a real ngif-serve process on loopback, HTTP calls, poses, validators."""

from __future__ import annotations

import http.client
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
import trimesh

REPO = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
HOST = "127.0.0.1"


def free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


@dataclass
class Reply:
    status: int
    headers: dict[str, str]  # lower-case names
    body: bytes

    def json(self) -> dict:
        return json.loads(self.body)


def call(
    port: int,
    method: str,
    path: str,
    body: bytes | dict | None = None,
    headers: dict | None = None,
    timeout: float = 120.0,
) -> Reply:
    """One HTTP request to the server on loopback."""
    data = json.dumps(body).encode() if isinstance(body, dict) else body
    conn = http.client.HTTPConnection(HOST, port, timeout=timeout)
    try:
        conn.request(method, path, body=data, headers=headers or {})
        resp = conn.getresponse()
        return Reply(resp.status, {k.lower(): v for k, v in resp.getheaders()}, resp.read())
    finally:
        conn.close()


def animate_bytes(pose: list[float], rid: str, **fields: object) -> bytes:
    """A whole ``POST /animate`` request as raw bytes, with request id ``rid``."""
    body = json.dumps({"pose": pose, **fields}).encode()
    head = (
        f"POST /animate HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(body)}\r\nX-Request-ID: {rid}\r\n\r\n"
    )
    return head.encode() + body


def decode_glb(body: bytes) -> trimesh.Trimesh:
    """The one mesh of a GLB reply, as stored (vertices, faces and normals unprocessed)."""
    scene = trimesh.load(io.BytesIO(body), file_type="glb", process=False)
    (mesh,) = scene.geometry.values()
    return mesh


def animate(port: int, pose: list[float], **fields: object) -> Reply:
    return call(port, "POST", "/animate", {"pose": pose, **fields}, {"Content-Type": "application/json"})


class ServerProcess:
    """``python -m ngif_serve`` in a subprocess, JSON logs captured to a file."""

    def __init__(
        self,
        tmp: Path,
        *args: str,
        wait_ready: bool = True,
        python: Path | str = sys.executable,
        cwd: Path = REPO,
        port: int | None = None,
    ) -> None:
        self.port = port or free_port()
        self.log_path = tmp / f"server-{self.port}.log"
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        cmd = [str(python), "-m", "ngif_serve", "--host", HOST, "--port", str(self.port), *args]
        with self.log_path.open("wb") as log:
            self.proc = subprocess.Popen(cmd, cwd=cwd, stdout=log, stderr=subprocess.STDOUT, env=env)
        self.wait_for("/v2/health/live", 200, 60)
        if wait_ready:
            self.wait_for("/v2/health/ready", 200, 120)

    def wait_for(self, path: str, status: int, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited ({self.proc.returncode}):\n{self.log_text()}")
            try:
                if call(self.port, "GET", path, timeout=5).status == status:
                    return
            except OSError:
                pass
            time.sleep(0.1)
        raise TimeoutError(f"{path} never returned {status}:\n{self.log_text()}")

    def log_text(self) -> str:
        return self.log_path.read_text(errors="replace")

    def log_records(self) -> list[dict]:
        return [json.loads(line) for line in self.log_text().splitlines() if line.strip()]

    def access_records(self, rid: str, seconds: float = 10) -> list[dict]:
        """The access log lines of request ``rid``, waiting up to ``seconds`` for one."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            mine = [r for r in self.log_records() if r["request_id"] == rid and "status" in r]
            if mine:
                return mine
            time.sleep(0.05)
        raise TimeoutError(f"no access line for {rid}")

    def metric(self, name: str) -> float:
        text = call(self.port, "GET", "/metrics").body.decode()
        values = [float(line.split()[-1]) for line in text.splitlines() if line.startswith(name + " ")]
        return values[0] if values else 0.0  # a series not there yet: a counter at 0

    def wait_metric(self, name: str, value: float, seconds: float = 30) -> None:
        end = time.monotonic() + seconds
        while self.metric(name) != value:
            if time.monotonic() > end:
                raise TimeoutError(f"{name} never reached {value}")
            time.sleep(0.02)

    def stop(self, sig: int = signal.SIGTERM, seconds: float = 60) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(seconds)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        return self.proc.returncode


def flip_weight_bytes(path: Path, out: Path, count: int = 64) -> None:
    """Copy ``path`` to ``out`` with ``count`` bytes inverted in the middle of its largest float
    initializer, in place in the file's bytes (as a bad disk or a bad copy would leave it)."""
    import onnx

    data = bytearray(path.read_bytes())
    floats = [t for t in onnx.load(str(path)).graph.initializer if t.data_type == onnx.TensorProto.FLOAT]
    raw = max(floats, key=lambda t: len(t.raw_data)).raw_data
    start = data.index(raw) + (len(raw) - count) // 2
    data[start : start + count] = bytes(b ^ 0xFF for b in data[start : start + count])
    out.write_bytes(bytes(data))


def without_metadata(path: Path, out: Path, *keys: str) -> None:
    """Copy the model at ``path`` to ``out`` without the metadata ``keys``."""
    import onnx

    model = onnx.load(str(path))
    kept = [(p.key, p.value) for p in model.metadata_props if p.key not in keys]
    del model.metadata_props[:]
    for key, value in kept:
        model.metadata_props.add(key=key, value=value)
    onnx.save(model, str(out))


def readiness(server: ServerProcess) -> Reply:
    """The readiness answer once the model has loaded or failed to (whichever it does)."""
    end = time.monotonic() + 120
    while time.monotonic() < end:
        reply = call(server.port, "GET", "/v2/health/ready")
        if reply.status == 200 or reply.json()["reason"] != "model loading":
            return reply
        time.sleep(0.1)
    raise TimeoutError(server.log_text())


def need_tool(path: Path | str | None, what: str) -> None:
    """Skip when a tool is missing locally; fail in CI, where .ci/serve_deps.sh installs it."""
    if path is None or not Path(path).exists():
        message = f"{what} missing: run .ci/serve_deps.sh"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


def validate_glb(path: Path) -> dict:
    """The Khronos glTF validator's report (npm gltf-validator, via node)."""
    script = HERE / "validate_glb.mjs"
    need_tool(HERE / "node_modules" / "gltf-validator", "npm gltf-validator")
    need_tool(shutil.which("node"), "node")
    out = subprocess.run(
        ["node", str(script), str(path)], capture_output=True, text=True, timeout=120, check=True
    )
    return json.loads(out.stdout)
