"""How many cores this process may use: its CPU affinity, capped by a cgroup CPU quota.

``docker run --cpus 2`` on a 64-core host leaves the affinity at 64 cores but lets the container
run only 2 at a time; 64 workers there would only queue for the quota.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

CGROUP = Path("/sys/fs/cgroup")


def cgroup_cpu_limit(root: Path = CGROUP) -> float | None:
    """CPUs the quota allows (cgroup v2 ``cpu.max``, else v1 ``cpu/cpu.cfs_quota_us``), None if none."""
    try:
        if (root / "cpu.max").is_file():
            quota, period = (root / "cpu.max").read_text().split()[:2]
            return None if quota == "max" else int(quota) / int(period)
        v1 = root / "cpu"
        if (v1 / "cpu.cfs_quota_us").is_file():
            quota_us = int((v1 / "cpu.cfs_quota_us").read_text())
            return None if quota_us <= 0 else quota_us / int((v1 / "cpu.cfs_period_us").read_text())
    except (OSError, ValueError):
        return None  # unreadable or unexpected contents: no known limit
    return None


def available_cores(root: Path = CGROUP) -> int:
    """Cores in the affinity mask, at most the quota rounded up; at least 1."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    limit = cgroup_cpu_limit(root)
    return max(1, min(cores, math.ceil(limit))) if limit is not None else cores
