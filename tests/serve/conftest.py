"""Fixtures for the server tests: fake models (built, never committed) and running servers."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fake_model import write_fake_model
from serve_helpers import ServerProcess


@pytest.fixture(scope="session")
def model_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("models")


@pytest.fixture(scope="session")
def fake_model(model_dir: Path) -> Path:
    """Capsule body only: cheap to evaluate."""
    return write_fake_model(model_dir / "fake.onnx")


@pytest.fixture(scope="session")
def slow_model(model_dir: Path) -> Path:
    """Capsule body plus dense MLP cost on both branches (≈0.4 MFLOP per point each)."""
    return write_fake_model(model_dir / "slow.onnx", mlp_width=256, mlp_layers=4)


@pytest.fixture(scope="session")
def server(fake_model: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    """One server on the fake model, shared by the tests that only send requests."""
    proc = ServerProcess(tmp_path_factory.mktemp("server"), "--model", str(fake_model), "--max-inflight", "2")
    yield proc
    proc.stop()
