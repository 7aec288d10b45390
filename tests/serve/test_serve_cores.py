"""The default --threads: the affinity mask, capped by a cgroup CPU quota (v2 and v1 layouts)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ngif_serve.engine.cores import available_cores, cgroup_cpu_limit

AFFINITY = len(os.sched_getaffinity(0))


def write(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    return root


@pytest.mark.parametrize(
    ("files", "limit"),
    [
        ({"cpu.max": "150000 100000\n"}, 1.5),
        ({"cpu.max": "max 100000\n"}, None),
        ({"cpu/cpu.cfs_quota_us": "100000\n", "cpu/cpu.cfs_period_us": "100000\n"}, 1.0),
        ({"cpu/cpu.cfs_quota_us": "-1\n", "cpu/cpu.cfs_period_us": "100000\n"}, None),
        ({"cpu.max": "garbage"}, None),
        ({}, None),
    ],
)
def test_quota_is_read_from_either_layout(tmp_path: Path, files: dict[str, str], limit: float | None) -> None:
    assert cgroup_cpu_limit(write(tmp_path, files)) == limit


def test_cores_are_the_affinity_capped_by_the_quota_rounded_up(tmp_path: Path) -> None:
    assert available_cores(write(tmp_path / "none", {})) == AFFINITY
    assert available_cores(write(tmp_path / "half", {"cpu.max": "50000 100000"})) == 1
    assert available_cores(write(tmp_path / "big", {"cpu.max": f"{200 * AFFINITY}000 1000"})) == AFFINITY
