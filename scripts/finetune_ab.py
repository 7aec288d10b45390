"""Side-by-side fine-tunes of a trained model: a cheap A/B of a training setting.

    python scripts/finetune_ab.py MODEL.pt --data data/dress --out runs/ft --steps 3000 \
        --variant ctrl={} --variant f05c='{"sdf_falloff": 0.005, "losses": {"sdf_clamped": 1.0}}'

Each variant continues MODEL.pt's last stage that fits f_CSDF (the bundled recipes' refine stage:
f_CSDF and f_def on the SDF and ‖Δp̄‖² losses, f_w frozen), with its networks and losses, for
`--steps` steps at the `--lr` cosine, from the same weights and the same seed, with the model's
training config overridden by the variant's JSON (fields of `StageConfig` replace the stage's, its
"losses" are added to the stage's, e.g. `'{"losses": {"displacement": 0.5}}'`, other fields are
`TrainConfig`'s), and writes OUT/NAME/model.pt; the data is loaded once. A variant with no override
(`{}`) is the control: what the extra steps alone do. Score them with one `ngif-eval`
(docs/evaluation.md). Minutes per variant where a from-scratch training takes most of an hour.
"""

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import torch

from ngif_train.cli_errors import run_cli
from ngif_train.model.checkpoint import load_checkpoint
from ngif_train.model.config import ConfigError, from_dict, to_dict
from ngif_train.training.config import StageConfig, TrainConfig, check_config, run_config
from ngif_train.training.dataset import TrainingData
from ngif_train.training.trainer import Trainer

# a variant's fields that set the fine-tuned stage (the rest are `TrainConfig`'s)
_STAGE_FIELDS = set(StageConfig.__dataclass_fields__) - {"name", "steps", "lr", "lr_final", "losses"}


def _variant(text: str) -> tuple[str, dict]:
    name, sep, override = text.partition("=")
    try:
        fields = json.loads(override) if sep else None
    except ValueError as exc:
        raise ConfigError(f"--variant {name}: not JSON ({exc})") from exc
    if not name or not isinstance(fields, dict):
        raise ConfigError(f"--variant {text!r}: expected NAME={{JSON object}}")
    return name, fields


def _main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", type=Path, help="trained model (model.pt)")
    parser.add_argument("--data", type=Path, required=True, help="the subject it was trained on")
    parser.add_argument("--out", type=Path, required=True, help="one run directory per variant below it")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--lr", type=float, nargs=2, default=(2e-4, 2e-5), help="cosine from, to")
    parser.add_argument("--variant", action="append", required=True, help="NAME=JSON (see above)")
    parser.add_argument("--seed", type=int, default=1, help="of every variant's batches")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    variants = [_variant(v) for v in args.variant]
    base = load_checkpoint(args.model)
    config = run_config(base.config, f"{args.model} config")
    # the model's own last stage that fits f_CSDF (the bundled recipes' refine), shorter, at a low lr
    last = [s for s in config.train.stages if "sdf" in s.train and s.losses.sdf][-1]
    runs = []
    for name, fields in variants:
        losses = {**to_dict(last.losses), **fields.pop("losses", {})}
        own = {k: fields.pop(k) for k in list(fields) if k in _STAGE_FIELDS}
        schedule = {"name": "finetune", "steps": args.steps, "lr": args.lr[0], "lr_final": args.lr[1]}
        raw_stage = {**to_dict(last), **schedule, **own, "losses": losses}
        stage = from_dict(StageConfig, raw_stage, f"--variant {name}")
        raw = {**to_dict(config.train), "seed": args.seed, **fields}
        train = from_dict(TrainConfig, raw, f"--variant {name}")
        run = dataclasses.replace(config, train=dataclasses.replace(train, stages=(stage,)))
        check_config(run)
        if (args.out / name / "model.pt").exists():
            raise ConfigError(f"{args.out / name} already holds a model: choose another --out")
        runs.append((name, run))
    data = TrainingData.load([args.data], config, workers=args.threads)
    for name, run in runs:
        out = args.out / name
        out.mkdir(parents=True, exist_ok=True)
        trainer = Trainer(run, data, out, None)
        trainer.model.load_state_dict(base.model.state_dict())
        start = time.perf_counter()
        path = trainer.run(progress=False)
        print(f"{name}: {args.steps} steps in {time.perf_counter() - start:.0f} s -> {path}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_cli("finetune_ab", _main))
