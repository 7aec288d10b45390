"""`ngif-eval --data DIR --model [NAME=]CKPT ... --out DIR`: meshes, metrics and comparisons.

For every frame of the held-out motions (`--part ood`: the out-of-distribution ones; or
`--frames`), each model's mesh at `--resolution` is scored against the scan (docs/metrics.md).
Writes OUT/NAME/meshes/*.ply, OUT/NAME/metrics.csv, OUT/results.md (a table per model, per motion
and overall, then a comparison) and OUT/renders/*.png (ground truth beside each model).
`--ceiling` adds OUT/ceiling/: each scan's own signed distance meshed the same way in the first
model's box, the best any model can score at that resolution. `--poses FILE` meshes a pose file instead.
"""

import argparse
import sys
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ngif_serve.engine.atomic import atomic_write_bytes, atomic_write_text
from ngif_train.cli_errors import run_cli
from ngif_train.data.layout import SubjectDir
from ngif_train.data.pose_file import read_pose_file
from ngif_train.errors import UsageError
from ngif_train.evaluation.evaluate import EvalSettings, FrameResult, evaluate_frames, mesh_frame, results_csv
from ngif_train.evaluation.table import metrics_table
from ngif_train.model.checkpoint import Checkpoint, load_checkpoint
from ngif_train.training.ablations import LABELS, variant
from ngif_train.viz.render import render_views

CEILING = "ceiling"  # the row and folder of --ceiling


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ngif-eval", description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    p.add_argument("--data", type=Path, required=True, help="subject directory (scans, split)")
    p.add_argument(
        "--model",
        action="append",
        required=True,
        metavar="[NAME=]CKPT",
        help="a trained model (repeat to compare; NAME defaults to its ablation)",
    )
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument(
        "--resolution", type=int, default=256, help="grid cells along the longest side (default 256)"
    )
    p.add_argument(
        "--part",
        choices=("test", "ood", "train"),
        default="test",
        help="split part: held-out sequences (test, default), out-of-distribution ones (ood), or train",
    )
    p.add_argument("--frames", nargs="+", metavar="ID", help="frame ids to evaluate instead of --part")
    p.add_argument("--every", type=int, default=1, help="evaluate every k-th frame (default 1: all)")
    p.add_argument("--render", type=int, default=4, help="frames to render as PNG comparisons (default 4)")
    p.add_argument(
        "--ceiling",
        action="store_true",
        help="also score the scans' own signed distance meshed the same way (the best possible)",
    )
    p.add_argument("--fscore-threshold", type=float, default=0.01, help="F-score distance (m, default 0.01)")
    p.add_argument("--poses", type=Path, metavar="FILE.npz", help="mesh the poses of this file (no metrics)")
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def _models(specs: list[str]) -> dict[str, Checkpoint]:
    models: dict[str, Checkpoint] = {}
    for spec in specs:
        name, _, path = spec.rpartition("=")
        checkpoint = load_checkpoint(Path(path))
        name = name or variant(checkpoint.model.config)
        if name == CEILING:
            raise UsageError(f"the name {CEILING!r} is --ceiling's: name the model otherwise (NAME=CKPT)")
        if name in models:
            raise UsageError(f"two models named {name!r}: name them NAME=CKPT")
        models[name] = checkpoint
    return models


def _label(name: str, resolution: int) -> str:
    if name == CEILING:
        return f"ceiling: the scan meshed at {resolution}³"
    return LABELS.get(name, name)


def _report(results: dict[str, list[FrameResult]], settings: EvalSettings) -> str:
    lines = [
        f"# Evaluation at {settings.resolution}³ (F-score at {100 * settings.fscore_threshold:g} cm)",
        "",
    ]
    for name, rows in results.items():
        lines += [
            f"## {_label(name, settings.resolution)}",
            "",
            metrics_table([(r.motion, r.metrics) for r in rows]),
        ]
    if len(results) > 1:
        every = [
            (_label(name, settings.resolution), r.metrics) for name, rows in results.items() for r in rows
        ]
        table = metrics_table(every, group_header="model").splitlines()[
            :-1
        ]  # a mean over models means nothing
        lines += ["## Comparison (all frames)", "", *table, ""]
    return "\n".join(lines)


def _evaluate(args: argparse.Namespace, models: dict[str, Checkpoint], settings: EvalSettings) -> None:
    subject = SubjectDir(args.data)
    frames = tuple(args.frames) if args.frames else subject.frames(args.part)[:: max(args.every, 1)]
    if not frames:
        raise UsageError(f"no frames to evaluate in part {args.part!r} of {args.data}")
    runs = [(name, checkpoint, False) for name, checkpoint in models.items()]
    if args.ceiling:
        runs.append((CEILING, next(iter(models.values())), True))
    results: dict[str, list[FrameResult]] = {}
    for name, checkpoint, ceiling in runs:
        out = args.out / name
        results[name] = evaluate_frames(
            checkpoint,
            subject,
            frames,
            settings,
            out / "meshes",
            progress=not args.no_progress,
            desc=name,
            ceiling=ceiling,
        )
        atomic_write_text(out / "metrics.csv", results_csv(results[name]))
    report = _report(results, settings)
    atomic_write_text(args.out / "results.md", report)
    print(report)
    import trimesh

    for frame_id in frames[:: max(len(frames) // max(args.render, 1), 1)][: args.render]:
        meshes = [subject.read_scan(frame_id)]
        meshes += [
            trimesh.load(args.out / name / "meshes" / f"{frame_id}.ply", process=False) for name in models
        ]
        render_views(
            meshes,
            args.out / "renders" / f"{frame_id}.png",
            titles=["ground truth", *(_label(n, args.resolution) for n in models)],
        )


def _mesh_poses(args: argparse.Namespace, models: dict[str, Checkpoint], settings: EvalSettings) -> None:
    poses = read_pose_file(args.poses)
    subject = SubjectDir(args.data)
    for name, checkpoint in models.items():
        betas = poses.betas if poses.betas is not None else np.asarray(checkpoint.info.betas)
        written = []
        for k in tqdm(range(len(poses.poses)), desc=name, disable=args.no_progress):
            rec = mesh_frame(checkpoint, subject, poses.poses[k], betas, poses.trans[k], settings)
            path = args.out / name / "poses" / f"{poses.name}_{k:04d}.ply"
            atomic_write_bytes(path, rec.mesh.export(file_type="ply"))
            written.append(rec.mesh)
        picks = written[:: max(len(written) // max(args.render, 1), 1)][: args.render]
        if picks:
            render_views(picks, args.out / "renders" / f"{name}_{poses.name}.png")
        print(f"ngif-eval: {name}: {len(written)} meshes in {args.out / name / 'poses'}")


def _main(argv: list[str] | None) -> int:
    args = _parser().parse_args(argv)
    torch.set_num_threads(max(args.threads, 1))
    if args.resolution < 8:
        raise UsageError("--resolution must be at least 8")
    settings = EvalSettings(resolution=args.resolution, fscore_threshold=args.fscore_threshold)
    models = _models(args.model)
    if args.poses and args.ceiling:
        raise UsageError("--ceiling scores scans: it does not go with --poses")
    if args.poses:
        _mesh_poses(args, models, settings)
    else:
        _evaluate(args, models, settings)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Console entry point."""
    return run_cli("ngif-eval", lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
