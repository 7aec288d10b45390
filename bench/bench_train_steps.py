"""Benchmark: milliseconds per training step of each stage, with and without the weight cache.

    python bench/bench_train_steps.py models/default/model.pt --data data/dress [--frames 40] [--steps 60]

Loads `--frames` of the subject's training frames (spread over its motions) and MODEL.pt (its
trained networks, its config's stages and batch sizes). For each stage it times `--steps` steps
with the cache (`train.cache_weights`, docs/training.md) and as many without, interleaved in
blocks of 10 so that a busy machine slows both alike, and the cache's fill per frame. Then the
recipe's minutes of steps on the whole training library: Σ steps × ms per step, plus the fill ×
frames where the cache is used. Prints the GEMM yardstick; nothing is asserted.
"""

import argparse
import copy
import dataclasses
import time
from pathlib import Path

import torch
from yardstick import measure_yardstick

from ngif_train.data.layout import SubjectDir
from ngif_train.model.checkpoint import load_checkpoint
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.training.config import RunConfig, StageConfig, run_config
from ngif_train.training.dataset import TrainingData, train_frames
from ngif_train.training.trainer import stage_loss, stage_optimizer
from ngif_train.training.weight_cache import fill_weight_cache, uses_cache

BLOCK = 10  # steps per timed block


def _step_timer(model: NeuralGIF, data: TrainingData, config: RunConfig, stage: StageConfig):
    """A function running one training step of `stage` (cached weights or not) and returning its
    seconds."""
    optimizer = stage_optimizer(model, stage)
    generator = torch.Generator().manual_seed(0)

    def step(cached: bool) -> float:
        tick = time.perf_counter()
        batch = data.sample(config, generator)
        if not cached:
            batch = dataclasses.replace(batch, cached_weights=None)
        loss, _ = stage_loss(model, batch, stage, config.train)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        return time.perf_counter() - tick

    return step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model", type=Path)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--steps", type=int, default=60, help="timed steps per stage and setting")
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(measure_yardstick())
    base = load_checkpoint(args.model)
    config = run_config(base.config, f"{args.model} config")
    subject = SubjectDir(args.data)
    everything = train_frames([subject], config.train.exclude_motions)[0]
    chosen = everything[:: max(1, len(everything) // args.frames)][: args.frames]
    data = TrainingData(
        [subject],
        [chosen],
        [subject.read_body()],
        nearest=config.model.skinning is None,
        diffused=any(s.losses.skinning_free for s in config.train.stages),
        train=config.train,
    )
    blocks = max(1, args.steps // BLOCK)
    total = {"without": 0.0, "with": 0.0}
    fill_per_frame = None
    print(f"{len(chosen)} of {len(everything)} training frames; {blocks * BLOCK} steps per setting\n")
    print("| stage | steps | ms/step without | ms/step with | ratio |")
    print("|---|---:|---:|---:|---:|")
    for stage in config.train.stages:
        model = copy.deepcopy(base.model)
        cached = uses_cache(model, stage, config.train)
        if cached and fill_per_frame is None:  # f_w is the trained one in every stage: one fill
            tick = time.perf_counter()
            fill_weight_cache(model, data, progress=False)
            fill_per_frame = (time.perf_counter() - tick) / len(chosen)
        step = _step_timer(model, data, config, stage)
        for _ in range(3):
            step(cached)  # warm-up
        seconds = {"without": 0.0, "with": 0.0}
        for _ in range(blocks):
            for setting in ("without", "with") if cached else ("without",):
                seconds[setting] += sum(step(setting == "with") for _ in range(BLOCK))
        ms = {k: v / (blocks * BLOCK) * 1e3 for k, v in seconds.items()}
        ms["with"] = ms["with"] if cached else ms["without"]
        for k in total:
            total[k] += ms[k] * stage.steps / 1e3
        print(
            f"| {stage.name} | {stage.steps} | {ms['without']:.1f} | "
            f"{ms['with']:.1f} | {ms['without'] / ms['with']:.2f} |"
        )
    if fill_per_frame is not None:
        fill = fill_per_frame * len(everything)
        frames = len(everything)
        print(f"\ncache fill: {fill_per_frame:.3f} s per frame, {fill / 60:.1f} min for {frames} frames")
        total["with"] += fill
    print(
        f"recipe on the whole library, minutes of steps: without the cache {total['without'] / 60:.1f}, "
        f"with it {total['with'] / 60:.1f} ({total['without'] / total['with']:.2f}× faster)"
    )


if __name__ == "__main__":
    main()
