"""Benchmark a whole motion → one animated GLB: frames/s of a walk (default 120 frames) at 128³ and
256³ through the CLI (``ngif-animate``), HTTP (``POST /animate/sequence`` on loopback) and Ray Data
with 1 and 2 meshing actors, side by side with the GEMM yardstick (seconds per frame in yardsticks);
and the GLB's size per frame.

    python bench/bench_motion.py                                     # the bundled tight model
    python bench/bench_motion.py --model ngif_serve/models/default.onnx --frames 30

Each figure is one run's wall time, start-up included (model load; Ray's actors, not ``ray.init``).
The CLI and the server use every usable core per frame; each Ray actor one core per frame.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "serve"))
from serve_helpers import HOST, REPO, ServerProcess, call
from yardstick import measure_yardstick

WALK_FPS = 30.0
# SMPL joints: left/right hip, knee, shoulder
HIPS, KNEES, SHOULDERS = (1, 2), (4, 5), (16, 17)


def walk(frames: int) -> np.ndarray:
    """[frames, 72] poses of a walk cycle (one stride a second): legs and arms swing, knees bend."""
    phase = 2 * np.pi * np.arange(frames) / WALK_FPS
    poses = np.zeros((frames, 72))
    for side, sign in enumerate((1, -1)):
        swing = sign * np.sin(phase)
        poses[:, 3 * HIPS[side]] = -0.5 * swing
        poses[:, 3 * KNEES[side]] = 0.6 * np.maximum(0.0, np.sin(phase + sign * 1.0))
        poses[:, 3 * SHOULDERS[side]] = 0.4 * swing
        poses[:, 3 * SHOULDERS[side] + 2] = sign * -1.2  # arms down
    return poses


def timed(run: Callable[[], Path]) -> tuple[float, int]:
    """Wall seconds of ``run`` and the size of the GLB it wrote."""
    start = time.perf_counter()
    glb = run()
    return time.perf_counter() - start, glb.stat().st_size


def cli(motion: Path, model: Path, resolution: int, out: Path) -> Path:
    ngif_animate = Path(sys.executable).with_name("ngif-animate")
    cmd = [str(ngif_animate), str(motion), str(out), "--model", str(model), "--resolution", str(resolution)]
    subprocess.run(cmd, check=True, capture_output=True)
    return out


def http(port: int, motion: Path, resolution: int, out: Path) -> Path:
    reply = call(
        port, "POST", f"/animate/sequence?resolution={resolution}", motion.read_bytes(), timeout=3600
    )
    assert reply.status == 200, reply.body[:300]
    out.write_bytes(reply.body)
    return out


def ray_batch(motion: Path, model: Path, resolution: int, workers: int, out_dir: Path) -> Path:
    from ngif_ray.batch import BatchJob, run_batch

    (glb,) = run_batch(BatchJob([motion], out_dir, model, resolution, workers))
    return glb


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", type=Path, default=REPO / "ngif_serve" / "models" / "tight.onnx")
    p.add_argument("--frames", type=int, default=120)
    p.add_argument("--resolutions", type=int, nargs="+", default=[128, 256])
    args = p.parse_args()
    yardstick = measure_yardstick()
    print(yardstick)
    print(f"model: {args.model.name}; a {args.frames}-frame walk at {WALK_FPS:g} fps\n")
    import ray

    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address=HOST, log_to_driver=False)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        motion = folder / "walk.json"
        motion.write_text(f'{{"fps": {WALK_FPS}, "poses": {walk(args.frames).tolist()}}}')
        server = ServerProcess(
            folder, "--model", str(args.model), "--deadline-s", "36000", "--max-frames", str(args.frames)
        )
        try:
            head = f"{'resolution':>10} {'path':>14} {'frames/s':>9} {'s/frame':>8} {'×yd':>6}"
            print(f"{head} {'KiB/frame':>10}")
            for resolution in args.resolutions:
                paths = {
                    "CLI": lambda r=resolution: cli(motion, args.model, r, folder / "cli.glb"),
                    "HTTP": lambda r=resolution: http(server.port, motion, r, folder / "http.glb"),
                    "Ray, 1 actor": lambda r=resolution: ray_batch(motion, args.model, r, 1, folder / "ray1"),
                    "Ray, 2 actors": lambda r=resolution: ray_batch(
                        motion, args.model, r, 2, folder / "ray2"
                    ),
                }
                for name, run in paths.items():
                    seconds, size = timed(run)
                    per_frame = seconds / args.frames
                    kib = size / args.frames / 1024
                    print(
                        f"{resolution:>9}³ {name:>14} {1 / per_frame:9.2f} {per_frame:8.2f}"
                        f" {yardstick.ratio(per_frame):6.2f} {kib:10.0f}",
                        flush=True,
                    )
        finally:
            server.stop()
            ray.shutdown()


if __name__ == "__main__":
    main()
