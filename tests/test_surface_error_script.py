"""scripts/surface_error_by_unposing.py: a model's |SDF| at the scan's surface by its un-posing error,
its distance to the body and the ambiguity of its nearest body vertex."""

import subprocess
import sys
from pathlib import Path

import pytest
from smoke_run import smoke_config

from ngif_train.training.ablations import ablation_config
from ngif_train.training.trainer import open_run

pytestmark = pytest.mark.slow  # trains two models

SCRIPT = Path(__file__).parents[1] / "scripts" / "surface_error_by_unposing.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True)


def test_bins_cover_every_surface_point_and_score_both_models(tiny_subject: Path, tmp_path: Path) -> None:
    config = smoke_config(steps=(5, 10, 10, 5))
    full = open_run(config, tiny_subject, tmp_path / "full", False).run(progress=False)
    nearest = ablation_config(config, "nearest_weights")
    a = open_run(nearest, tiny_subject, tmp_path / "a", False).run(progress=False)
    done = _run(str(full), "--data", str(tiny_subject), "--against", str(a), "--every", "1")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    points = int(lines[0].split()[0])
    tables: list[list[list[str]]] = []  # by un-posing error, distance to the body, ambiguity
    for line in lines:
        if line.startswith("| ") and "share" in line:
            tables.append([])
        elif line.startswith("| ") and "–" in line:
            tables[-1].append(line.split("|")[1:-1])
    assert points > 0 and len(tables) == 3
    for rows in tables:  # each table's bins hold every point once
        shares = [float(row[1]) for row in rows]
        assert rows and abs(sum(shares) - 100.0) < 0.1 * len(rows)
        for row in rows:
            model, theirs = float(row[2]), float(row[3])
            assert model >= 0 and theirs >= 0
    assert lines[-1].startswith("un-posed > 5 mm off, by joint:")
    refused = _run(str(a), "--data", str(tiny_subject))  # (a) has no mapping of its own to bin by
    assert refused.returncode != 0 and "has no f_w" in refused.stderr
    assert "Traceback" not in refused.stderr
