"""Benchmark: build a subject, train a model on it, time both, evaluate against the targets.

    python bench/bench_train.py --garment dress --data data/dress --out runs/bench \
        --config models/default/train_config.json [--eval-every 1]
    python bench/bench_train.py --garment shapes --data data/shapes --out runs/bench_shapes \
        --config models/shapes/train_config.json --eval-every 4

Builds the subject first when `--data` does not exist (`ngif-data build --garment G`, timed;
`shapes`: the multi-shape set of `ngif-data build-shapes`, unclothed, scored on its unseen shapes
inside the training range by `scripts/eval_shapes.py`).
Prints the build and training wall times (process start to model.pt, data loading included), the
FLOPs per point of the model, the evaluation table on the held-out sequences at 256³ and each
target of the subject with the measured figure and its ceiling (`ngif-eval --ceiling`: the scans'
own signed distance meshed the same way). A figure, not a test: nothing is asserted.
"""

import argparse
import csv
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from yardstick import measure_yardstick

from ngif_train.data.shape_set import read_manifest
from ngif_train.model.checkpoint import load_checkpoint
from ngif_train.model.flops import count_flops

TARGETS = {  # per subject, on the held-out sequences (docs/evaluation.md)
    "tight": (("iou", ">=", 0.97), ("p2s_mm", "<=", 5.0), ("fscore", ">=", 98.5), ("ghost_pct", "<=", 0.5)),
    "dress": (("iou", ">=", 0.93), ("p2s_mm", "<=", 8.0), ("fscore", ">=", 90.0), ("ghost_pct", "<=", 1.0)),
    "shapes": (("iou", ">=", 0.97), ("p2s_mm", "<=", 3.2), ("fscore", ">=", 99.0)),  # unseen shapes inside
}
TRAIN_MINUTES_SHAPES = 60.0
BUILD_MINUTES = 20.0
TRAIN_MINUTES = 45.0


def _run(args: list[str]) -> None:
    subprocess.run([sys.executable, "-m", *args], check=True)


def _means(paths: list[Path]) -> tuple[list[dict[str, str]], dict[str, float]]:
    """The rows of these metrics.csv files and their means."""
    rows = []
    for path in paths:
        with open(path, newline="") as f:
            rows += list(csv.DictReader(f))
    keys = ("iou", "p2s_mm", "fscore", "ghost_pct", "seconds")
    return rows, {k: float(np.mean([float(r[k]) for r in rows])) for k in keys}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--garment", choices=sorted(TARGETS), default="dress")
    parser.add_argument("--data", type=Path, default=Path("data/dress"))
    parser.add_argument("--out", type=Path, default=Path("runs/bench"))
    parser.add_argument("--config", type=Path, help="config override (default: the default config)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--eval-every", type=int, default=1, help="evaluate every k-th held-out frame")
    parser.add_argument("--resolution", type=int, default=256)
    args = parser.parse_args()
    yardstick = measure_yardstick()
    print(yardstick)
    shapes = args.garment == "shapes"
    build = None
    if not args.data.exists():
        start = time.perf_counter()
        code = "from ngif_train.data.cli import main; main()"
        build_args = ["build-shapes", "--garment", "none"] if shapes else ["build", "--garment", args.garment]
        command = [sys.executable, "-c", code, *build_args, "--out", str(args.data)]
        subprocess.run([*command, "--quiet"], check=True)
        build = (time.perf_counter() - start) / 60
    train = ["ngif_train.training.cli", "--data", str(args.data), "--out", str(args.out / "run")]
    train += ["--threads", str(args.threads), "--no-progress"]
    if args.config:
        train += ["--config", str(args.config)]
    start = time.perf_counter()
    _run(train)
    wall = (time.perf_counter() - start) / 60
    model = args.out / "run" / "model.pt"
    flops = count_flops(load_checkpoint(model).model.config)
    if shapes:
        script = Path(__file__).resolve().parents[1] / "scripts" / "eval_shapes.py"
        command = [
            str(script),
            str(args.data),
            str(model),
            str(args.out / "eval"),
            "--every",
            str(args.eval_every),
        ]
        subprocess.run([sys.executable, *command], check=True)
        inside = [args.out / "eval" / s.name for s in read_manifest(args.data) if s.role == "test"]
        paths = {run: [d / run / "metrics.csv" for d in inside] for run in ("shapes", "ceiling")}
    else:
        evaluate = ["ngif_train.evaluation.cli", "--data", str(args.data), "--model", str(model)]
        evaluate += ["--out", str(args.out / "eval"), "--resolution", str(args.resolution)]
        evaluate += ["--every", str(args.eval_every), "--threads", str(args.threads), "--no-progress"]
        _run([*evaluate, "--ceiling"])
        paths = {run: [args.out / "eval" / run / "metrics.csv"] for run in ("full", "ceiling")}
    (rows, mean), (_, ceiling) = (_means(p) for p in paths.values())
    limit = TRAIN_MINUTES_SHAPES if shapes else TRAIN_MINUTES
    if build is not None:
        print(
            f"\ndata build wall time: {build:.1f} min (target ≤ {BUILD_MINUTES:g} min; "
            f"{yardstick.times(build * 60)})"
        )
    print(
        f"\ntraining wall time: {wall:.1f} min (target ≤ {limit:g} min, {args.threads} threads; "
        f"{yardstick.times(wall * 60)})"
    )
    print(f"FLOPs per point: SDF path {flops.sdf_path / 1e6:.3f} M, normals {flops.normals / 1e6:.3f} M more")
    print(
        f"meshing: {mean['seconds']:.1f} s per frame at {args.resolution}³ ({len(rows)} held-out frames; "
        f"{yardstick.times(mean['seconds'])})"
    )
    for key, op, bound in TARGETS[args.garment]:
        ok = mean[key] >= bound if op == ">=" else mean[key] <= bound
        verdict = "met" if ok else "MISSED"
        print(
            f"{key}: {mean[key]:.4g} (target {op} {bound:g}) {verdict}; the scans meshed: {ceiling[key]:.4g}"
        )


if __name__ == "__main__":
    main()
