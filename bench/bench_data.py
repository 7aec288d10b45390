"""Seconds per frame of `synth` and `prepare` (and samples/s), measured side by side in one run.

    python bench/bench_data.py [--frames 6] [--workers 1]

Runs on a fresh temporary subject (the dressed default mannequin, library motions), single
process by default so the figures are per core; a GEMM yardstick makes machines comparable.
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch
from yardstick import measure_yardstick

from ngif_train.data.prepare import SampleCounts, prepare_subject
from ngif_train.data.synthesize import synthesize_subject


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frames", type=int, default=6, help="frames per motion (3 motions; default 6)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1: per-core figures)")
    args = p.parse_args()
    torch.set_num_threads(2)
    print(measure_yardstick())
    counts = SampleCounts()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "bench"
        motions = ("walk", "jumping_jacks", "kick")
        s = synthesize_subject(
            root, motions=motions, frames_per_motion=args.frames, workers=args.workers, progress=False
        )
        r = prepare_subject(root, counts=counts, workers=args.workers, progress=False)
        size = np.mean([f.stat().st_size for f in (root / "samples").glob("*.npz")]) / 1e6
    n = s.frames
    print(f"frames: {n} ({', '.join(motions)}), workers: {args.workers}")
    print(f"synth:   {s.seconds / n:6.2f} s/frame   (total {s.seconds:.1f} s, includes worker start-up)")
    print(
        f"prepare: {r.seconds / n:6.2f} s/frame   {r.samples_per_frame * n / r.seconds:,.0f} samples/s   "
        f"({r.samples_per_frame:,} samples/frame, {size:.1f} MB/frame)"
    )
    print(f"ratio prepare/synth: {r.seconds / s.seconds:.1f}x")


if __name__ == "__main__":
    main()
