"""The training loop: stages, optimisers, checkpoints every interval, exact resume, the final model.

    RUN/config.json       the resolved config          RUN/loss.csv, RUN/loss.png   the loss log
    RUN/checkpoint.pt     latest state (with optimiser and RNG states, for --resume)
    RUN/model.pt          the trained model alone (what ngif-eval and ngif-export read)

A resumed run replays exactly what the killed one would have done: the model, the optimiser of
the current stage, the batch generator's state and the step all come from the checkpoint.
"""

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

import ngif_train
from ngif_serve.engine.atomic import atomic_write_text
from ngif_train.errors import NgifError
from ngif_train.model.checkpoint import Checkpoint, CheckpointInfo, load_checkpoint, save_checkpoint
from ngif_train.model.config import to_dict
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.training.config import (
    RunConfig,
    StageConfig,
    TrainConfig,
    check_config,
    load_config,
    run_config,
)
from ngif_train.training.dataset import Batch, TrainingData
from ngif_train.training.loss_log import LossLog
from ngif_train.training.losses import step_losses
from ngif_train.training.weight_cache import cache_for_stage, uses_cache

CHECKPOINT = "checkpoint.pt"
MODEL = "model.pt"


class TrainingError(NgifError, ValueError):
    """A run that cannot start or continue (its message is one line)."""


@dataclass
class _Progress:
    """Running means of the loss terms since the last log row, and an EMA for the progress bar."""

    sums: dict[str, float]
    count: int = 0
    ema: dict[str, float] | None = None

    def add(self, values: dict[str, float]) -> None:
        for k, v in values.items():
            self.sums[k] = self.sums.get(k, 0.0) + v
        self.count += 1
        self.ema = (
            dict(values)
            if self.ema is None
            else {k: 0.9 * self.ema.get(k, v) + 0.1 * v for k, v in values.items()}
        )

    def flush(self) -> dict[str, float]:
        means = {k: v / max(self.count, 1) for k, v in self.sums.items()}
        self.sums, self.count = {}, 0
        return means


def stage_lr(stage: StageConfig, step_in_stage: int) -> float:
    """Cosine decay from `lr` to `lr_final` over the stage."""
    t = step_in_stage / max(stage.steps - 1, 1)
    return stage.lr_final + 0.5 * (stage.lr - stage.lr_final) * (1.0 + math.cos(math.pi * t))


def _network(model: NeuralGIF, name: str) -> torch.nn.Module:
    module = {
        "skinning": model.skinning,
        "displacement": model.displacement,
        "sdf": model.sdf_net,
        "normals": model.normal_net,
        "shape_displacement": model.shape_net,
    }[name]
    assert module is not None  # check_config guarantees it
    return module


def stage_optimizer(model: NeuralGIF, stage: StageConfig) -> torch.optim.Adam:
    """Freeze `model` but the networks `stage` trains; a fresh Adam over theirs at the stage's lr."""
    trained = [_network(model, name) for name in stage.train]
    model.requires_grad_(False)
    for module in trained:
        module.requires_grad_(True)
    return torch.optim.Adam([p for module in trained for p in module.parameters()], lr=stage.lr)


def stage_loss(
    model: NeuralGIF, batch: Batch, stage: StageConfig, train: TrainConfig
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """One batch's loss under `stage`'s weights, and its unweighted terms."""
    terms = step_losses(model, batch, stage, train)
    loss = sum(getattr(stage.losses, k) * v for k, v in terms.items())
    assert isinstance(loss, torch.Tensor)
    return loss, terms


class Trainer:
    """One run directory: starts a run, or resumes the one it holds."""

    def __init__(
        self, config: RunConfig, data: TrainingData, run_dir: Path, resume: Checkpoint | None
    ) -> None:
        self.config = config
        self.data = data
        self.run_dir = run_dir
        torch.manual_seed(config.train.seed)
        self.model = NeuralGIF(config.model, data.bodies[0].skeleton)
        self.model.set_bodies(data.bodies)
        self.generator = torch.Generator().manual_seed(config.train.seed)
        self.step = 0
        self.seconds = 0.0
        self.optimizer_state: tuple[int, dict] | None = None
        if resume is not None:
            assert resume.training is not None
            self.model.load_state_dict(resume.model.state_dict())
            self.generator.set_state(resume.training["generator"])
            self.step = int(resume.training["step"])
            self.seconds = float(resume.training["seconds"])
            self.optimizer_state = (int(resume.training["stage"]), resume.training["optimizer"])
        self.log = LossLog(run_dir, self.step)
        atomic_write_text(run_dir / "config.json", config.to_json())

    def run(self, progress: bool = True) -> Path:
        """Train to the end of the last stage; returns the path of the final model."""
        stages = self.config.train.stages
        bar = tqdm(
            total=self.config.train.total_steps,
            initial=self.step,
            disable=not progress,
            dynamic_ncols=True,
            mininterval=1.0,
            desc="ngif-train",
        )
        start = 0
        try:
            for index, stage in enumerate(stages):
                end = start + stage.steps
                if self.step < end:
                    self._run_stage(index, stage, start, bar, progress)
                start = end
        finally:
            bar.close()
        self.log.plot()
        return self._save(final=True)

    def _run_stage(self, index: int, stage: StageConfig, start: int, bar: tqdm, progress: bool) -> None:
        tick = time.perf_counter()
        if uses_cache(self.model, stage, self.config.train):
            steps_ahead = self._frozen_steps_ahead(index, start)
            cache_for_stage(self.model, self.data, steps_ahead, self.config.train, progress)
        else:
            self.data.drop_weights()
        self.seconds += time.perf_counter() - tick  # the cache stands in for the steps' own f_w
        optimizer = stage_optimizer(self.model, stage)
        if self.optimizer_state is not None and self.optimizer_state[0] == index and self.step > start:
            optimizer.load_state_dict(self.optimizer_state[1])
        self.optimizer_state = None
        tracker = _Progress(sums={})
        train = self.config.train
        end = start + stage.steps
        while self.step < end:
            tick = time.perf_counter()
            lr = stage_lr(stage, self.step - start)
            for group in optimizer.param_groups:
                group["lr"] = lr
            batch = self.data.sample(self.config, self.generator)
            loss, terms = stage_loss(self.model, batch, stage, train)
            if not torch.isfinite(loss):
                values = ", ".join(f"{k}={v.item():.3g}" for k, v in terms.items())
                raise TrainingError(
                    f"loss is not finite at step {self.step + 1} (stage {stage.name}: {values}); "
                    "lower the learning rate or check the data"
                )
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            self.step += 1
            self.seconds += time.perf_counter() - tick
            tracker.add({"loss": loss.item(), **{k: v.item() for k, v in terms.items()}})
            bar.update(1)
            if tracker.ema is not None:
                text = " ".join(f"{k}={v:.3g}" for k, v in tracker.ema.items())
                bar.set_postfix_str(f"{stage.name} {text}", refresh=False)
            if self.step % train.log_every == 0 or self.step == end:
                self.log.append(
                    {
                        "step": self.step,
                        "stage": stage.name,
                        **tracker.flush(),
                        "lr": lr,
                        "seconds": round(self.seconds, 3),
                    }
                )
            if self.step % train.checkpoint_every == 0 or self.step == end:
                self._save(final=False, training={"stage": index, "optimizer": optimizer.state_dict()})
                self.log.plot()

    def _frozen_steps_ahead(self, index: int, start: int) -> int:
        """Steps left from stage `index` (which starts at step `start`) to the next stage that
        trains f_w: the steps one fill of the weight cache serves."""
        steps = start - self.step
        for stage in self.config.train.stages[index:]:
            if not uses_cache(self.model, stage, self.config.train):
                break
            steps += stage.steps
        return steps

    def _save(self, final: bool, training: dict[str, Any] | None = None) -> Path:
        info = CheckpointInfo(
            betas=tuple(float(b) for b in np.mean([b.betas for b in self.data.bodies], 0)),
            bounds_margin=self.data.bounds_margin,
            provenance=self._provenance(),
            betas_range=self.data.betas_range,
        )
        config = to_dict(self.config)
        if final:
            path = self.run_dir / MODEL
            save_checkpoint(path, self.model, config, info)
            return path
        assert training is not None
        state = {
            **training,
            "step": self.step,
            "seconds": self.seconds,
            "generator": self.generator.get_state(),
        }
        path = self.run_dir / CHECKPOINT
        save_checkpoint(path, self.model, config, info, training=state)
        return path

    def _provenance(self) -> dict[str, Any]:
        excluded = self.config.train.exclude_motions
        subjects = [
            {
                "data": str(s.root.resolve()),
                "subject": str((s.read_meta() if s.meta_path.is_file() else {}).get("name", s.root.name)),
                "train_motions": [m for m in s.read_split().train if m not in excluded],
            }
            for s in self.data.subjects
        ]
        # one subject: its entries at the top level; several: one list per entry
        where = subjects[0] if len(subjects) == 1 else {k: [s[k] for s in subjects] for k in subjects[0]}
        return {
            **where,
            "train_frames": len(self.data.frame_ids),
            "steps": self.step,
            "total_steps": self.config.train.total_steps,
            "train_seconds": round(self.seconds, 1),
            "seed": self.config.train.seed,
            "ngif_version": ngif_train.__version__,
            "torch_version": str(torch.__version__),
            "saved": datetime.now(UTC).isoformat(timespec="seconds"),
        }


def open_run(
    config: RunConfig | None, data_dirs: Path | Sequence[Path], run_dir: Path, resume: bool
) -> Trainer:
    """A Trainer for `run_dir` on the subject(s) in `data_dirs` (one per body shape): a new run, or
    (with `resume`) the one it holds, whose stored config is used unless `config` is given (then
    they must agree). A resume without a checkpoint starts anew (with RUN_DIR/config.json when
    there is one)."""
    checkpoint_path = run_dir / CHECKPOINT
    previous = None
    if checkpoint_path.exists() or (run_dir / MODEL).exists():
        if not resume:
            raise TrainingError(
                f"{run_dir} already holds a run: pass --resume to continue it, or choose another --out"
            )
        if checkpoint_path.exists():
            previous = load_checkpoint(checkpoint_path)
            if previous.training is None:
                raise TrainingError(f"{checkpoint_path}: holds no training state to resume from")
    if previous is not None:
        stored = run_config(previous.config, f"{checkpoint_path} config")
        if config is not None and config != stored:
            raise TrainingError(
                f"--config differs from the config of the run in {run_dir}; resume without --config"
            )
        config = stored
    if config is None and (run_dir / "config.json").is_file():  # killed before its first checkpoint
        config = load_config(run_dir / "config.json")
    config = config or RunConfig()
    check_config(config)
    # refused data leaves no empty run_dir behind; the scans' distances on as many processes as threads
    data = TrainingData.load(data_dirs, config, workers=torch.get_num_threads())
    run_dir.mkdir(parents=True, exist_ok=True)
    return Trainer(config, data, run_dir, previous)
