"""Load benchmark of ngif-serve over loopback: concurrent 256³ clients against one real server.

At each concurrency level (8, 16, 32 by default) every client sends ``--requests-per-client``
``POST /animate`` one after another; a 503 is that request's answer (no retry), so the run is
bounded by levels × clients × requests. Prints a GEMM yardstick (to compare machines), then per
level: status counts, p50/p95/max latency of the 200s (p50 also in yardsticks), the slowest 503
and whether every 503 carried Retry-After (goal: only 200 and 503, each 503 under 100 ms), and the
server's RSS and peak RSS before the first level and after each. Exits 1 if any status other than
200 or 503 came back.

    python bench/bench_load.py                          # the bundled default model
    python bench/bench_load.py --requests-per-client 4 --levels 8 16 32 64
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "serve"))
from fake_model import POSES
from serve_helpers import HOST, ServerProcess
from yardstick import Yardstick, measure_yardstick

from ngif_serve.api.settings import default_model_path

SHED_GOAL_MS = 100.0


@dataclass(frozen=True)
class Answer:
    status: int
    ms: float
    retry_after: bool


async def client(http: httpx.AsyncClient, index: int, requests: int, resolution: int) -> list[Answer]:
    """One client: ``requests`` requests one after another, poses cycled."""
    poses = list(POSES.values())
    answers = []
    for i in range(requests):
        body = {"pose": poses[(index + i) % len(poses)], "resolution": resolution}
        start = time.perf_counter()
        reply = await http.post("/animate", json=body)
        ms = (time.perf_counter() - start) * 1e3
        answers.append(Answer(reply.status_code, ms, "retry-after" in reply.headers))
    return answers


async def level(port: int, clients: int, requests: int, resolution: int) -> list[Answer]:
    """``clients`` concurrent clients, each on its own connection."""
    limits = httpx.Limits(max_connections=clients, max_keepalive_connections=clients)
    async with httpx.AsyncClient(base_url=f"http://{HOST}:{port}", limits=limits, timeout=300) as http:
        runs = await asyncio.gather(*(client(http, i, requests, resolution) for i in range(clients)))
    return [answer for run in runs for answer in run]


def rss_mib(pid: int) -> tuple[float, float]:
    """The process's resident set and its peak (VmRSS, VmHWM), MiB."""
    fields = dict(line.split(":", 1) for line in Path(f"/proc/{pid}/status").read_text().splitlines())
    return tuple(int(fields[key].split()[0]) / 1024 for key in ("VmRSS", "VmHWM"))


def row(clients: int, answers: list[Answer], rss: tuple[float, float], yardstick: Yardstick) -> str:
    statuses = Counter(a.status for a in answers)
    ok = [a.ms for a in answers if a.status == 200]
    shed = [a for a in answers if a.status == 503]
    p50, p95, top = (np.percentile(ok, q) for q in (50, 95, 100)) if ok else (np.nan,) * 3
    shed_max = max((a.ms for a in shed), default=np.nan)
    return (
        f"{clients:7d} {len(answers):5d}  {' '.join(f'{s}×{n}' for s, n in sorted(statuses.items())):22s}"
        f"{p50:9.0f} {yardstick.ratio(p50 / 1e3):7.2f} {p95:9.0f} {top:9.0f} {shed_max:10.1f}"
        f" {sum(not a.retry_after for a in shed):9d}"
        f"{rss[0]:9.0f} {rss[1]:9.0f}"
    )


def misses(answers: list[Answer]) -> tuple[int, int]:
    """Statuses other than 200 and 503; 503s at or over the goal or without Retry-After."""
    shed = [a for a in answers if a.status == 503]
    return (
        sum(a.status not in (200, 503) for a in answers),
        sum(a.ms >= SHED_GOAL_MS or not a.retry_after for a in shed),
    )


def run_levels(srv: ServerProcess, args: argparse.Namespace, yardstick: Yardstick) -> tuple[int, int]:
    """Every level in turn, one table row each; the misses of all of them."""
    rss = rss_mib(srv.proc.pid)
    print(f"server RSS before: {rss[0]:.0f} MiB (peak {rss[1]:.0f} MiB)")
    print(
        f"\n{args.resolution}³, {args.requests_per_client} request(s) per client; 200s: latency (ms); "
        "p50 in yardsticks (×yd); 503s: slowest (ms), how many lacked Retry-After; "
        "server RSS after the level (MiB)"
    )
    print(
        f"{'clients':>7s} {'sent':>5s}  {'statuses':22s}{'p50':>9s} {'×yd':>7s} {'p95':>9s} {'max':>9s}"
        f" {'503 max':>10s} {'no R-A':>9s}{'RSS':>9s} {'peak':>9s}"
    )
    unexpected, slow_shed = 0, 0
    for clients in args.levels:
        answers = asyncio.run(level(srv.port, clients, args.requests_per_client, args.resolution))
        print(row(clients, answers, rss_mib(srv.proc.pid), yardstick))
        other, slow = misses(answers)
        unexpected, slow_shed = unexpected + other, slow_shed + slow
    return unexpected, slow_shed


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", type=Path, default=default_model_path(), help="ONNX model (default: bundled)")
    p.add_argument("--levels", type=int, nargs="+", default=[8, 16, 32], help="concurrent clients")
    p.add_argument("--requests-per-client", type=int, default=1, help="requests each client sends per level")
    p.add_argument("--resolution", type=int, default=256)
    p.add_argument("--max-inflight", default="1", help="server --max-inflight")
    p.add_argument("--max-queue", default="8", help="server --max-queue")
    args = p.parse_args()

    yardstick = measure_yardstick()
    print(yardstick)
    print(f"model: {args.model}; server --max-inflight {args.max_inflight} --max-queue {args.max_queue}")
    with tempfile.TemporaryDirectory() as tmp:
        server_args = ["--max-inflight", args.max_inflight, "--max-queue", args.max_queue]
        srv = ServerProcess(Path(tmp), "--model", str(args.model), *server_args)
        try:
            unexpected, slow_shed = run_levels(srv, args, yardstick)
        finally:
            srv.stop()
    print(
        f"\ngoal (only 200/503; every 503 < {SHED_GOAL_MS:.0f} ms with Retry-After): "
        f"{unexpected} other statuses, {slow_shed} 503s slower or without Retry-After"
    )
    sys.exit(1 if unexpected else 0)


if __name__ == "__main__":
    main()
