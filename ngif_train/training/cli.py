"""`ngif-train --data DIR [DIR ...] --out RUN_DIR [--config FILE] [--ablation NAME] [--resume]`: train a
Neural-GIF on one subject, or a multi-shape one on several (subject directories or shape sets)."""

import argparse
import sys
from pathlib import Path

import torch

from ngif_train.cli_errors import run_cli
from ngif_train.data.shape_set import training_dirs
from ngif_train.training.ablations import ABLATIONS, ablation_config
from ngif_train.training.config import RunConfig, load_config
from ngif_train.training.trainer import open_run


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ngif-train", description=__doc__)
    parser.add_argument(
        "--data",
        type=Path,
        nargs="+",
        help="subject directory with prepared samples (docs/data.md); several, or a shape set "
        "(`ngif-data build-shapes`), for a multi-shape model",
    )
    parser.add_argument(
        "--out", type=Path, help="run directory: config.json, loss.csv/png, checkpoint.pt, model.pt"
    )
    parser.add_argument("--config", type=Path, help="JSON file overriding parts of the default config")
    parser.add_argument(
        "--ablation",
        choices=ABLATIONS,
        default="full",
        help="train an ablation of the paper's Table 2 instead of the full model",
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue the run in --out (with its stored config)"
    )
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads (default 2)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--print-config", action="store_true", help="print the resolved config as JSON and exit"
    )
    return parser


def _main(argv: list[str] | None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    torch.set_num_threads(max(args.threads, 1))
    config: RunConfig | None = None
    if args.config or not args.resume or args.ablation != "full":
        config = ablation_config(load_config(args.config), args.ablation)
    if args.print_config:
        sys.stdout.write((config or RunConfig()).to_json())
        return 0
    if args.data is None or args.out is None:
        parser.error("--data and --out are required")
    trainer = open_run(config, training_dirs(args.data), args.out, args.resume)
    model = trainer.run(progress=not args.no_progress)
    print(f"ngif-train: wrote {model} ({trainer.step} steps, {trainer.seconds / 60:.1f} min of training)")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Console entry point."""
    return run_cli("ngif-train", lambda: _main(argv))


if __name__ == "__main__":
    sys.exit(main())
