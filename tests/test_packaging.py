"""Packaging: every package is listed in pyproject.toml; the server needs no torch."""

import subprocess
import sys
import tomllib
from pathlib import Path

from setuptools import find_packages

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_is_listed() -> None:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = {p for p in find_packages(ROOT, include=["ngif_train*", "ngif_serve*"])}
    found |= {"ngif_export" + p[len("export") :] for p in find_packages(ROOT, include=["export*"])}
    assert found <= listed, f"add to pyproject.toml packages: {sorted(found - listed)}"
    assert config["package-dir"] == {"ngif_export": "export"}


def test_export_folder_imports_as_ngif_export() -> None:
    out = subprocess.run(
        [sys.executable, "-c", "import ngif_export; print(ngif_export.__file__)"],
        capture_output=True,
        text=True,
        cwd="/",
        check=True,
    )
    assert Path(out.stdout.strip()).parent == ROOT / "export"


def test_server_dependencies_exclude_torch() -> None:
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    assert not [d for d in deps if d.lower().startswith("torch")]
    train = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]["train"]
    assert "torch==2.13.0" in train
