"""The Dockerfile's install steps, run outside Docker (no engine here): they give a working server."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path
from urllib.parse import urlsplit

import pytest
from fake_model import POSES
from packaging.specifiers import SpecifierSet
from serve_helpers import REPO, ServerProcess, animate

from ngif_serve.api.settings import Settings
from ngif_serve.cli import build_parser

DOCKERFILE = (REPO / "Dockerfile").read_text()
RUNTIME_STAGE = DOCKERFILE.split("AS viewer", 1)[1].split("\nFROM ", 1)[1]


def instructions(stage: str, keyword: str) -> list[str]:
    """Instruction arguments, continuation lines joined."""
    joined = re.sub(r"\\\n\s*", " ", stage)
    return [line.split(None, 1)[1] for line in joined.splitlines() if line.startswith(keyword + " ")]


def _healthcheck() -> list[str]:
    """The HEALTHCHECK's command (exec form)."""
    (health,) = instructions(RUNTIME_STAGE, "HEALTHCHECK")
    return json.loads(health.split("CMD ", 1)[1])


def test_dockerfile_conventions() -> None:
    """The image runs a Python the package supports, as a non-root user; it starts the server on all
    interfaces at the port it exposes, and health-checks that port."""
    python = re.match(r"python:(\d+\.\d+)", RUNTIME_STAGE).group(1)
    requires = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["requires-python"]
    assert SpecifierSet(requires).contains(f"{python}.0"), (python, requires)
    (user,) = instructions(RUNTIME_STAGE, "USER")
    assert user not in ("root", "0")
    (port,) = instructions(RUNTIME_STAGE, "EXPOSE")
    (cmd,) = instructions(RUNTIME_STAGE, "CMD")
    argv = json.loads(cmd)  # exec form: the server gets SIGTERM itself
    assert argv[:3] == ["python", "-m", "ngif_serve"]
    settings = Settings(**vars(build_parser().parse_args(argv[3:])))
    assert settings.host == "0.0.0.0" and settings.port == int(port)
    (url,) = re.findall(r"http://[^'\"]+", " ".join(_healthcheck()))
    assert urlsplit(url).port == int(port)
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
    # ServerProcess binds loopback and a free port instead of the CMD's 0.0.0.0:8000
    srv = ServerProcess(tmp_path, "--model", str(fake_model), python=python, cwd=tmp_path)
    try:
        reply = animate(srv.port, POSES["a_pose"], resolution=64)
        assert reply.status == 200 and reply.headers["content-type"] == "model/gltf-binary"
        (port,) = instructions(RUNTIME_STAGE, "EXPOSE")
        probe = [
            str(python) if a == "python" else a.replace(f":{port}/", f":{srv.port}/") for a in _healthcheck()
        ]
        assert subprocess.run(probe, capture_output=True, timeout=30).returncode == 0
    finally:
        srv.stop()
