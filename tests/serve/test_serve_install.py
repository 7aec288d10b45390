"""The Dockerfile's install steps, run outside Docker (no engine here): they give a working server."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from fake_model import POSES
from serve_helpers import REPO, ServerProcess, animate

DOCKERFILE = (REPO / "Dockerfile").read_text()
RUNTIME_STAGE = DOCKERFILE.split("AS viewer", 1)[1].split("\nFROM ", 1)[1]


def instructions(stage: str, keyword: str) -> list[str]:
    """Instruction arguments, continuation lines joined."""
    joined = re.sub(r"\\\n\s*", " ", stage)
    return [line.split(None, 1)[1] for line in joined.splitlines() if line.startswith(keyword + " ")]


def test_dockerfile_conventions() -> None:
    assert RUNTIME_STAGE.startswith("python:3.11-slim")
    assert "torch" not in DOCKERFILE.replace("no torch", "")
    (user,) = instructions(RUNTIME_STAGE, "USER")
    assert user not in ("root", "0")
    (health,) = instructions(RUNTIME_STAGE, "HEALTHCHECK")
    assert "/v2/health/live" in health and "CMD [" in health
    (cmd,) = instructions(RUNTIME_STAGE, "CMD")
    assert json.loads(cmd)[:3] == ["python", "-m", "ngif_serve"]  # exec form
    ignored = (REPO / ".dockerignore").read_text().split()
    assert {"**/.git", "**/.venv", "tests"} <= set(ignored)


@pytest.mark.slow
def test_docker_install_steps_give_a_working_server(fake_model: Path, tmp_path: Path) -> None:
    src, venv = tmp_path / "src", tmp_path / "opt-ngif"
    skip = shutil.ignore_patterns("__pycache__", "node_modules", "*.egg-info")
    for copy in instructions(RUNTIME_STAGE, "COPY"):
        parts = copy.split()
        if parts[0].startswith("--from="):
            continue  # the viewer stage's output: our checkout has it from vendor.sh
        *sources, dest = parts
        for source in sources:
            target = src / (source if dest == "./" else dest)
            target.parent.mkdir(parents=True, exist_ok=True)
            if (REPO / source).is_dir():
                shutil.copytree(REPO / source, target, ignore=skip)
            else:
                shutil.copy2(REPO / source, target)
    for run in instructions(RUNTIME_STAGE, "RUN"):
        if "/opt/ngif" not in run or "default_model_path" in run:
            continue  # the default-model check: that model is added to the tree separately
        command = run.replace("/opt/ngif", str(venv)).replace("/src", str(src))
        command = re.sub(r"^python ", f"{sys.executable} ", command)
        done = subprocess.run(command, shell=True, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    python = venv / "bin" / "python"
    probe = (
        "import importlib.util as u; print(u.find_spec('torch') is None, u.find_spec('ngif_serve').origin)"
    )
    no_torch, origin = subprocess.run(
        [python, "-c", probe], capture_output=True, text=True, check=True, cwd=tmp_path
    ).stdout.split()
    assert no_torch == "True" and origin.startswith(str(venv))
    args = json.loads(instructions(RUNTIME_STAGE, "CMD")[0])[3:]
    assert args == ["--host", "0.0.0.0", "--port", "8000"]  # ServerProcess binds loopback and a free port
    srv = ServerProcess(tmp_path, "--model", str(fake_model), python=python, cwd=tmp_path)
    try:
        reply = animate(srv.port, POSES["a_pose"], resolution=64)
        assert reply.status == 200 and reply.headers["content-type"] == "model/gltf-binary"
    finally:
        srv.stop()
