"""Packaging: every package is listed in pyproject.toml; the server needs no torch."""

import subprocess
import sys
import tomllib
from importlib.metadata import version
from pathlib import Path

from packaging.requirements import Requirement
from setuptools import find_packages

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_is_listed() -> None:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = {p for p in find_packages(ROOT, include=["ngif_train*", "ngif_serve*", "ngif_ray*"])}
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


def test_training_runs_the_torch_it_pins() -> None:
    """The train extra pins one torch build exactly, and this environment has that build."""
    train = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]["train"]
    (torch,) = [r for r in map(Requirement, train) if r.name == "torch"]
    assert [s.operator for s in torch.specifier] == ["=="]
    assert torch.specifier.contains(version("torch")), (str(torch), version("torch"))


def test_one_version_source() -> None:
    """Both packages report pyproject.toml's version, read from the installed distribution."""
    import ngif_serve
    import ngif_train

    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert ngif_train.__version__ == ngif_serve.__version__ == version("ngif") == declared
