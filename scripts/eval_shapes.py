"""Score a multi-shape model on a shape set's unseen shapes, beside the paper's Table 3.

    python scripts/eval_shapes.py data/shapes runs/shapes/model.pt runs/eval_shapes [--every 4]

Runs ``ngif-eval`` (the served mesher, 256³) on the held-out motions of every ``test`` shape
(inside the training range) and ``beyond`` shape (±3σ) of the set's ``shapes.json``, into
OUT/NAME/ (its log in OUT/NAME/ngif-eval.log; a shape with both scored there is kept), with the
ceiling (`ngif-eval --ceiling`: the scans' own signed distance meshed the same way, the best any
model can score), then prints the per-shape figures and a table per role: Point2Surface, IoU,
F@1cm and ghost area (docs/metrics.md), the ceiling's, and beyond ÷ inside.
"""

import argparse
import csv
import statistics
import subprocess
import sys
from pathlib import Path

from ngif_train.data.shape_set import read_manifest

# Neural-GIF's Table 3 (Point2Surface mm / IoU) and LEAP's beside it
PAPER = {
    "DFAUST": (3.35, 0.963, 3.42, 0.958),
    "MoVi": (3.20, 0.969, 3.19, 0.969),
    "SMPL": (3.18, 0.971, 3.26, 0.968),
}
COLUMNS = ("p2s_mm", "iou", "fscore", "ghost_pct")


RUNS = ("shapes", "ceiling")  # the model's folder in OUT/NAME/, and the ceiling's


def _score(data: Path, checkpoint: Path, out: Path, every: int) -> dict[str, list[dict[str, float]]]:
    metrics = {run: out / run / "metrics.csv" for run in RUNS}
    if not all(path.exists() for path in metrics.values()):
        command = [sys.executable, "-m", "ngif_train.evaluation.cli", "--data", str(data), "--out", str(out)]
        options = ["--model", f"shapes={checkpoint}", "--ceiling", "--every", str(every), "--render", "1"]
        out.mkdir(parents=True, exist_ok=True)
        log = out / "ngif-eval.log"  # its own tables: OUT/NAME/results.md
        with log.open("w") as f:
            if subprocess.run([*command, *options, "--no-progress"], stdout=f).returncode:
                sys.exit(f"eval_shapes: ngif-eval failed on {data} (its error above; output in {log})")
    scores = {}
    for run, path in metrics.items():
        with path.open() as f:
            scores[run] = [{k: float(row[k]) for k in COLUMNS} for row in csv.DictReader(f)]
    return scores


def _mean(rows: list[dict[str, float]]) -> dict[str, float]:
    return {k: statistics.fmean(r[k] for r in rows) for k in COLUMNS}


def _line(label: str, m: dict[str, float], frames: int) -> str:
    figures = f"{m['p2s_mm']:.2f} | {m['iou']:.3f} | {m['fscore']:.1f} | {m['ghost_pct']:.2f}"
    return f"| {label} | {frames} | {figures} |"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("shape_set", type=Path)
    p.add_argument("checkpoint", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--every", type=int, default=4, help="every k-th held-out frame (default 4)")
    args = p.parse_args()
    shapes = [s for s in read_manifest(args.shape_set) if s.role in ("test", "beyond")]
    if not shapes:
        sys.exit(f"eval_shapes: {args.shape_set} has no test or beyond shapes")
    head = "| shapes | frames | P2S mm | IoU | F@1cm % | ghost % |\n|---|---:|---:|---:|---:|---:|"
    rows: dict[str, list[dict[str, float]]] = {"test": [], "beyond": []}
    ceiling: dict[str, list[dict[str, float]]] = {"test": [], "beyond": []}
    print(head)
    for shape in shapes:
        scored = _score(args.shape_set / shape.name, args.checkpoint, args.out / shape.name, args.every)
        rows[shape.role] += scored["shapes"]
        ceiling[shape.role] += scored["ceiling"]
        label = f"{shape.name} ({shape.role})"
        print(_line(label, _mean(scored["shapes"]), len(scored["shapes"])), flush=True)
        print(_line(f"{label}, ceiling", _mean(scored["ceiling"]), len(scored["ceiling"])), flush=True)
    print(f"\n{head}")
    means = {role: _mean(r) for role, r in rows.items() if r}
    for role, label in (("test", "inside the range"), ("beyond", "beyond it (±3σ)")):
        if role in means:
            print(_line(label, means[role], len(rows[role])))
            print(_line(f"{label}: ceiling (the scans meshed)", _mean(ceiling[role]), len(ceiling[role])))
    if len(means) == 2:
        print(
            f"\nbeyond ÷ inside, P2S: {means['beyond']['p2s_mm'] / means['test']['p2s_mm']:.2f} (goal ≤ 1.5)"
        )
    print(
        "\npaper, Table 3 (P2S mm / IoU; LEAP beside): "
        + "; ".join(f"{k} {a:.2f} / {b:.3f} ({c:.2f} / {d:.3f})" for k, (a, b, c, d) in PAPER.items())
    )


if __name__ == "__main__":
    main()
