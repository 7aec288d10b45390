"""Benchmark ngif-serve end to end over loopback HTTP, on one or more backends (``--device``).

Prints, in one run: a fixed GEMM yardstick (to compare machines); then per device the SDF graph's
points/s by chunk size (``--chunk-points``), as served (chunks side by side) and as one
multi-threaded call; p50/p95 latency of ``POST /animate`` at 128³ and 256³ over the viewer
presets, then over one frame of each held-out test sequence (ngif_train's motion library, never
trained on; ``--no-held-out``: presets only) (p50 and p95 also in yardsticks, each against the
yardstick measured just before and after its requests; goals at 256³: p50 ≤ 1.0, p95 ≤ 1.5) with
the per-stage breakdown from ``Server-Timing``; network queries against dense grids; the normal
stage's share of a request; throughput at client concurrency 1, 2, 4 (``--throughput-requests
0``: none); a table of the devices side by side; and last, per pose at 256³, the SDF queries
against the fewest that give the mesh (``--dense``: taken from the dense grid, whose served mesh,
cavities filled, is compared face for face).

    python bench/bench_serve.py                      # the fake model (tests/serve/fake_model.py)
    python bench/bench_serve.py --fake-mlp-width 256 # fake with ≈1 MFLOP/point of MLP per branch
    python bench/bench_serve.py --model ngif_serve/models/default.onnx --devices cpu openvino
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # viewer_presets
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "serve"))
from fake_model import POSES, write_fake_model
from serve_helpers import ServerProcess, animate
from viewer_presets import viewer_presets
from yardstick import Yardstick, measure_yardstick

from ngif_serve.api.settings import Settings
from ngif_serve.engine.backends import BACKENDS
from ngif_serve.engine.cavities import fill_cavities
from ngif_serve.engine.extraction import crossed_corners, sample_sdf
from ngif_serve.engine.graph_cut import prune_to_outputs
from ngif_serve.engine.grid import plan_grid
from ngif_serve.engine.meshing import Mesh, extract_mesh
from ngif_serve.engine.model_file import read_model
from ngif_serve.engine.runtime import Body, GraphSession, ModelRuntime, load_runtime

PRESETS = {name: pose.tolist() for name, pose in viewer_presets().items()}  # the poses timed
STAGES = ("queue", "joints", "grid", "grid_net", "mc", "normals", "glb", "total")
RESOLUTIONS = (128, 256)


def held_out_poses() -> dict[str, list[float]]:
    """The middle frame of each held-out test sequence (ngif_train's motion library; never trained
    on), or none where ngif_train is not installed."""
    try:
        from ngif_train.synth.motions import TEST_MOTIONS, motion_poses
    except ImportError:
        return {}
    frames = {name.removeprefix("test_"): motion_poses(name) for name in TEST_MOTIONS}
    return {name: poses[len(poses) // 2].tolist() for name, poses in frames.items()}


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q))


def latency(
    port: int, resolution: int, repeats: int, poses: dict[str, list[float]], label: str
) -> tuple[float, Yardstick]:
    """Print the latency figures at ``resolution`` over ``repeats`` requests, ``poses`` cycled
    (``label`` names them); return the p50 (s) and the yardstick it is read against: the mean of
    one measured just before these requests and one just after (a shared machine's load drifts
    within a run; the two are printed)."""
    names = list(poses)
    before = measure_yardstick()
    stages: dict[str, list[float]] = {s: [] for s in STAGES}
    by_pose: dict[str, list[float]] = {name: [] for name in names}
    queries: dict[str, tuple[int, int, int]] = {}  # pose → grid, normals, dense tight box
    for i in range(repeats):
        name = names[i % len(names)]
        reply = animate(port, poses[name], resolution=resolution)
        assert reply.status == 200, reply.body[:300]
        for stage, ms in re.findall(r"(\w+);dur=([\d.]+)", reply.headers["server-timing"]):
            stages[stage].append(float(ms))
        by_pose[name].append(stages["total"][-1])
        queries[name] = tuple(
            int(reply.headers[f"x-ngif-queries-{kind}"]) for kind in ("grid", "normals", "dense")
        )
    after = measure_yardstick()
    yardstick = Yardstick((before.seconds + after.seconds) / 2)
    total = stages["total"]
    print(f"\n{resolution}³  ({repeats} requests, {label})")
    print(
        f"  yardstick {before.seconds:.2f} s before these requests, {after.seconds:.2f} s after: "
        f"read against their mean, {yardstick.seconds:.2f} s"
    )
    p50, p95 = percentile(total, 50), percentile(total, 95)
    print(
        f"  latency  p50 {p50:8.1f} ms   p95 {p95:8.1f} ms   "
        f"(p50 {yardstick.times(p50 / 1e3)}, p95 {yardstick.times(p95 / 1e3)})"
    )
    print("  stages (p50 ms): " + "  ".join(f"{s} {statistics.median(stages[s]):.1f}" for s in STAGES[:-1]))
    share = [n / t for n, t in zip(stages["normals"], total, strict=True)]
    print(f"  normal stage: p50 {100 * statistics.median(share):.1f} % of the request (goal ≤ 10 %)")
    cube = (resolution + 1) ** 3
    print(f"  by pose: p50 ms, queries (grid + normals), fewer than dense tight box / {resolution}³ cube")
    for name, (grid, normals, dense) in queries.items():
        print(
            f"    {name:16s} {statistics.median(by_pose[name]):8.1f} ms   {grid:9,} + {normals:7,}"
            f"   {dense / grid:5.1f}× / {cube / grid:5.1f}×"
        )
    return p50 / 1e3, yardstick


def network_rate(model_path: Path, threads: int, device: str, chunks: list[int]) -> dict[int, float]:
    """Points/s of the SDF-only graph on ``device`` by chunk size, as the server runs it (chunks side
    by side on ``threads`` single-core calls) and as one call after another on ``threads`` cores;
    returns the served points/s by chunk size."""
    model, info = read_model(model_path)
    body = Body.of(POSES["walk"], [0.0] * 10, [0.0, 0.0, 0.0])
    runtime = ModelRuntime(model, info, threads, 1, backend=device)
    intra = GraphSession(prune_to_outputs(model, ["sdf"]), device, call_threads=threads)
    joints = runtime.joints(body)
    rng = np.random.default_rng(0)
    low, high = joints.min(0) - info.bounds_margin, joints.max(0) + info.bounds_margin
    points = rng.uniform(low, high, (1 << 17, 3)).astype(np.float32)

    def one_after_another(chunk: int) -> None:
        for start in range(0, len(points), chunk):
            intra.run(body, points[start : start + chunk])

    print(f"\nSDF graph points/s by chunk size ({len(points):,} points, {threads} threads, best of 3)")
    rates = {}
    for chunk in chunks:
        runtime.chunk_points = chunk  # the same sessions, only the split of the points changes
        served = min(_timed(lambda: runtime.sdf(body, points, lambda: None)) for _ in range(3))
        serial = min(_timed(lambda c=chunk: one_after_another(c)) for _ in range(3))
        rates[chunk] = len(points) / served
        print(
            f"  chunk {chunk:6d}: side by side (served) {rates[chunk]:10,.0f}   "
            f"one call on {threads} threads {len(points) / serial:10,.0f}   ({serial / served:.2f}×)"
        )
    return rates


def minimum_queries(
    model: Path, device: str, resolution: int, dense: bool, poses: dict[str, list[float]]
) -> None:
    """Per pose: the served band's SDF queries against the fewest that give its mesh (the
    distinct corners of the cells it crosses); ``dense``: that minimum from the dense grid, whose
    mesh the band's must equal face for face."""
    settings = Settings()
    runtime = load_runtime(model, settings.threads, settings.chunk_points, backend=device)
    source = "the dense grid" if dense else "the served field"
    print(f"\n{resolution}³ queries against the minimum (goal ≤ 2×), the minimum from {source}:")
    for name, pose in poses.items():
        body = Body.of(pose, [0.0] * 10, [0.0] * 3)
        plan = plan_grid(runtime.joints(body), runtime.info.bounds_margin, resolution)

        def sdf(points: np.ndarray, body: Body = body) -> np.ndarray:
            return runtime.sdf(body, points, lambda: None)

        field = sample_sdf(plan, sdf, settings.band_lipschitz, settings.fine_band_lipschitz)
        whole = sample_sdf(plan, sdf, settings.band_lipschitz, settings.fine_band_lipschitz, phased=False)
        minimum, note = crossed_corners(field.values), ""
        if dense:
            values = plan.dense(sdf)
            minimum = crossed_corners(values)
            band, full = extract_mesh(plan, field.values, field.cell_mask), extract_mesh(plan, values, None)
            served, dense_served = fill_cavities(band, plan), fill_cavities(full, plan)
            note = (
                "   served mesh = dense"
                if _same_mesh(served, dense_served)
                else f"   served mesh ≠ dense ({len(served.faces)} vs {len(dense_served.faces)} faces)"
            )
            if not _same_mesh(band, full):  # e.g. a cavity's speck the band's bound did not reach
                note += f", before the cavity fill {len(band.faces)} vs {len(full.faces)}"
        print(
            f"    {name:16s} {field.queries:9,} queries  minimum {minimum:9,}"
            f"  {field.queries / minimum:5.2f}×"
            f"   per level {field.queries_per_level}{note}"
            f"   (every child's corners at once: {whole.queries / minimum:4.2f}×)"
        )


def _same_mesh(a: Mesh, b: Mesh) -> bool:
    """Face for face, vertices within 1e-6 m."""
    return (
        a.faces.shape == b.faces.shape
        and np.array_equal(a.faces, b.faces)
        and np.allclose(a.vertices, b.vertices, atol=1e-6)
    )


def _timed(fn: Callable[[], object]) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def throughput(port: int, resolution: int, requests: int) -> None:
    if not requests:
        return
    print(f"\nthroughput at {resolution}³ ({requests} requests per level)")
    poses = list(POSES.values())
    for concurrency in (1, 2, 4):
        start = time.perf_counter()
        with ThreadPoolExecutor(concurrency) as pool:
            codes = list(
                pool.map(
                    lambda i: animate(port, poses[i % len(poses)], resolution=resolution).status,
                    range(requests),
                )
            )
        wall = time.perf_counter() - start
        print(f"  concurrency {concurrency}: {requests / wall:6.2f} req/s  (statuses {sorted(set(codes))})")


@dataclass(frozen=True)
class DeviceRun:
    """One device's summary figures."""

    points_per_s: float  # the SDF graph as served, at the server's chunk size
    p50_s: dict[str, float]  # "128³ presets", "256³ held-out", … → p50 latency of POST /animate
    yardsticks: dict[str, Yardstick]  # the same keys → the yardstick measured around its requests


def run_device(device: str, model: Path, server_args: list[str], args: argparse.Namespace) -> DeviceRun:
    """Every figure of one device: network rate, latency at 128³ and 256³, throughput."""
    print(f"\n=== --device {device}")
    chunk = int(args.chunk_points or Settings().chunk_points)
    rates = network_rate(
        model, int(args.threads or Settings().threads), device, sorted({1024, 4096, 16384, chunk})
    )
    with tempfile.TemporaryDirectory() as tmp:
        srv = ServerProcess(Path(tmp), *server_args, "--device", device)
        try:
            print(
                f"server: --max-inflight {args.max_inflight}"
                + (f" --threads {args.threads}" if args.threads else "")
            )
            measured = {
                f"{r}³ presets": latency(srv.port, r, args.repeats, PRESETS, "the viewer presets cycled")
                for r in RESOLUTIONS
            }
            for r in RESOLUTIONS if args.held_out else ():
                label = f"one frame of each held-out sequence: {', '.join(args.held_out)}"
                measured[f"{r}³ held-out"] = latency(srv.port, r, len(args.held_out), args.held_out, label)
            throughput(srv.port, args.throughput_resolution, args.throughput_requests)
        finally:
            srv.stop()
    return DeviceRun(
        rates[chunk], {k: m[0] for k, m in measured.items()}, {k: m[1] for k, m in measured.items()}
    )


def summary(runs: dict[str, DeviceRun], yardstick: Yardstick) -> None:
    """The devices side by side, with the p50s in yardsticks (each against its own block's)."""
    print(f"\ndevices side by side ({yardstick}); p50 in ms and in yardsticks")
    keys = list(next(iter(runs.values())).p50_s)
    print(f"  {'device':10s} {'SDF pts/s':>12s}" + "".join(f" {k:>20s}" for k in keys))
    for device, run in runs.items():
        cells = "".join(
            f" {run.p50_s[k] * 1e3:11.0f} {run.yardsticks[k].ratio(run.p50_s[k]):8.2f}" for k in keys
        )
        print(f"  {device:10s} {run.points_per_s:12,.0f}{cells}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", type=Path, help="ONNX model (default: build the fake model)")
    p.add_argument("--fake-mlp-width", type=int, default=0, help="fake model: MLP width per branch (0: none)")
    p.add_argument("--fake-mlp-layers", type=int, default=8, help="fake model: MLP layers per branch")
    p.add_argument(
        "--repeats", type=int, default=10, help="requests per resolution for p50/p95 (viewer presets cycled)"
    )
    p.add_argument("--throughput-requests", type=int, default=8, help="requests per concurrency level")
    p.add_argument("--throughput-resolution", type=int, default=128)
    p.add_argument("--max-inflight", default="1", help="server --max-inflight")
    p.add_argument("--threads", default=None, help="server --threads (default: the server's)")
    p.add_argument("--chunk-points", default=None, help="server --chunk-points (default: the server's)")
    p.add_argument("--fine-band-lipschitz", default=None, help="server --fine-band-lipschitz")
    p.add_argument("--devices", nargs="+", choices=BACKENDS, default=["cpu"], help="server --device, in turn")
    p.add_argument(
        "--dense",
        action="store_true",
        help="minimum from the dense grid, with the mesh compared (slow at 256³)",
    )
    p.add_argument("--no-held-out", action="store_true", help="the viewer presets only")
    args = p.parse_args()
    args.held_out = {} if args.no_held_out else held_out_poses()

    yardstick = measure_yardstick()
    print(yardstick)
    with tempfile.TemporaryDirectory() as tmp:
        model = args.model
        if model is None:
            model = write_fake_model(
                Path(tmp) / "fake.onnx", mlp_width=args.fake_mlp_width, mlp_layers=args.fake_mlp_layers
            )
            w, n = args.fake_mlp_width, args.fake_mlp_layers
            mflop = 2 * (3 * w + (n - 1) * w * w + w) / 1e6 if w else 0.0
            print(
                f"model: fake (capsules{f' + MLP {w}×{n}, ≈{mflop:.2f} MFLOP/point per branch' if w else ''})"
            )
        else:
            print(f"model: {model}")
        server_args = ["--model", str(model), "--max-inflight", args.max_inflight, "--max-queue", "16"]
        if args.threads:
            server_args += ["--threads", args.threads]
        if args.chunk_points:
            server_args += ["--chunk-points", args.chunk_points]
        if args.fine_band_lipschitz:
            server_args += ["--fine-band-lipschitz", args.fine_band_lipschitz]
        runs = {device: run_device(device, model, server_args, args) for device in args.devices}
        minimum_queries(model, args.devices[0], 256, args.dense, PRESETS | args.held_out)
    summary(runs, yardstick)


if __name__ == "__main__":
    main()
