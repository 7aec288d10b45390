"""Before / after, side by side: ``POST /animate`` on a 'before' server and on an 'after' one,
requests alternated (the order flips every round) so both see the same load on a shared machine.
The before server runs from another source tree (e.g. a ``git worktree`` of the previous commit,
with its own bundled models), or from this one with another model file (``--before-model``).

Prints per resolution the GEMM yardstick measured before and after the requests, each server's
p50 / p95 and normal-stage share, and after ÷ before: the median of the paired ratios (same
preset, back to back) and the ratio of the p50s.

    git worktree add /tmp/before HEAD~2
    python bench/bench_serve_ab.py --before-tree /tmp/before --model tight
    python bench/bench_serve_ab.py --model tight --before-model runs/x/model.onnx  # two graphs
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # viewer_presets
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "serve"))
from serve_helpers import REPO, ServerProcess, animate
from viewer_presets import viewer_presets
from yardstick import measure_yardstick

# This venv's editable install of ngif is a meta-path finder that wins over PYTHONPATH: the other
# tree's server gets a sitecustomize that removes it, so it imports that tree's packages.
SITECUSTOMIZE = """import sys
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
"""


@contextmanager
def environment(**values: str):
    saved = dict(os.environ)
    os.environ.update(values)
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


def timings(reply) -> dict[str, float]:
    assert reply.status == 200, reply.body[:300]
    return {k: float(v) for k, v in re.findall(r"(\w+);dur=([\d.]+)", reply.headers["server-timing"])}


def compare(servers: dict[str, ServerProcess], resolution: int, rounds: int) -> None:
    presets = {name: pose.tolist() for name, pose in viewer_presets().items()}
    total: dict[str, list[float]] = {label: [] for label in servers}
    normals: dict[str, list[float]] = {label: [] for label in servers}
    paired: list[float] = []
    before = measure_yardstick().seconds
    for r in range(rounds):
        for pose in presets.values():
            got = {}
            for label in servers if r % 2 == 0 else reversed(servers):
                stages = timings(animate(servers[label].port, pose, resolution=resolution))
                got[label] = stages["total"]
                total[label].append(stages["total"])
                normals[label].append(stages["normals"] / stages["total"])
            paired.append(got["after"] / got["before"])
    after = measure_yardstick().seconds
    yardstick = (before + after) / 2
    print(
        f"\n{resolution}³: {rounds} rounds × {len(presets)} viewer presets per server, alternated; "
        f"yardstick {before:.2f} s before, {after:.2f} s after (mean {yardstick:.2f} s)"
    )
    for label, times in total.items():
        p50 = statistics.median(times)
        print(
            f"  {label:6s}  p50 {p50:7.1f} ms ({p50 / 1e3 / yardstick:.2f} yd)   p95 "
            f"{statistics.quantiles(times, n=20)[-1]:7.1f} ms   normal stage "
            f"{100 * statistics.median(normals[label]):.1f} %"
        )
    ratio = statistics.median(total["after"]) / statistics.median(total["before"])
    print(f"  after ÷ before: paired {statistics.median(paired):.3f}, p50s {ratio:.3f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--before-tree", type=Path, help="source tree of the 'before' server (default: this one)")
    p.add_argument("--model", default="default", help="bundled model name in both trees (default: default)")
    p.add_argument("--before-model", type=Path, help="the before server's model file (default: --model's)")
    p.add_argument("--after-model", type=Path, help="the after server's model file (default: --model's)")
    p.add_argument("--resolutions", type=int, nargs="+", default=[128, 256])
    p.add_argument("--rounds", type=int, default=4, help="rounds over the viewer presets per resolution")
    args = p.parse_args()
    bundled = f"ngif_serve/models/{args.model}.onnx"
    before = str(args.before_model.resolve()) if args.before_model else bundled
    after = str(args.after_model.resolve()) if args.after_model else bundled
    with tempfile.TemporaryDirectory() as tmp:
        site = Path(tmp) / "site"
        site.mkdir()
        (site / "sitecustomize.py").write_text(SITECUSTOMIZE)
        tree = args.before_tree.resolve() if args.before_tree else REPO
        with environment(PYTHONPATH=f"{site}{os.pathsep}{tree}"):
            old = ServerProcess(Path(tmp), "--model", before, cwd=tree)
        servers = {"before": old}
        try:
            servers["after"] = ServerProcess(Path(tmp), "--model", after)
            print(f"before: {before} served from {tree}; after: {after} served from {REPO}")
            for resolution in args.resolutions:
                compare(servers, resolution, args.rounds)
        finally:
            for server in servers.values():
                server.stop()


if __name__ == "__main__":
    main()
