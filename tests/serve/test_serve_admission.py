"""Admission control (503 + Retry-After when full), deadlines (504) and the drain on SIGTERM."""

from __future__ import annotations

import asyncio
import signal
import threading
import time
from pathlib import Path

import pytest
from fake_model import POSES
from serve_helpers import Reply, ServerProcess, animate, call

from ngif_serve.api.admission import Admission, OverloadedError


def in_background(port: int, resolution: int) -> tuple[threading.Thread, list[Reply]]:
    out: list[Reply] = []
    thread = threading.Thread(target=lambda: out.append(animate(port, POSES["walk"], resolution=resolution)))
    thread.start()
    return thread, out


def test_full_queue_is_503_with_retry_after(slow_model: Path, tmp_path: Path) -> None:
    srv = ServerProcess(
        tmp_path,
        "--model",
        str(slow_model),
        "--max-inflight",
        "1",
        "--max-queue",
        "1",
        "--retry-after-s",
        "3",
    )
    try:
        running, first = in_background(srv.port, 128)
        srv.wait_metric("ngif_inflight", 1)
        queued, second = in_background(srv.port, 64)
        srv.wait_metric("ngif_queue_depth", 1)
        rejected = animate(srv.port, POSES["a_pose"], resolution=64)
        assert rejected.status == 503 and rejected.headers["retry-after"] == "3"
        assert rejected.json()["error"]["code"] == "overloaded"
        for t in (running, queued):
            t.join(120)
        assert first[0].status == 200 and second[0].status == 200
        assert (
            float(second[0].headers["server-timing"].split("queue;dur=")[1].split(",")[0]) > 50
        )  # it waited
    finally:
        srv.stop()


def test_deadline_is_504_running_or_queued(slow_model: Path, tmp_path: Path) -> None:
    srv = ServerProcess(tmp_path, "--model", str(slow_model), "--max-inflight", "1", "--deadline-s", "0.5")
    try:
        running, first = in_background(srv.port, 256)
        srv.wait_metric("ngif_inflight", 1)
        # The queued request is as heavy as the running one: it cannot finish in whatever slack
        # remains of its own deadline once the first one has been cut off (a light one could).
        queued = animate(srv.port, POSES["a_pose"], resolution=256)
        running.join(120)
        for reply in (first[0], queued):
            assert reply.status == 504 and reply.json()["error"]["code"] == "deadline_exceeded"
        srv.wait_metric("ngif_inflight", 0)
        assert animate(srv.port, POSES["a_pose"], resolution=32, normals="mesh").status == 200
    finally:
        srv.stop()


def test_drain_answers_not_ready_while_in_flight_work_completes(slow_model: Path, tmp_path: Path) -> None:
    """SIGTERM: readiness 503 (never connection refused) and new requests 503 while the running
    request completes with 200; then the process exits 0."""
    srv = ServerProcess(tmp_path, "--model", str(slow_model), "--drain-s", "120")
    running, result = in_background(srv.port, 256)
    srv.wait_metric("ngif_inflight", 1)
    srv.proc.send_signal(signal.SIGTERM)
    probes, refused = [], 0
    while running.is_alive():
        try:
            probes.append(call(srv.port, "GET", "/v2/health/ready", timeout=10))
        except ConnectionRefusedError:
            refused += not result  # the listener may close once the answer is on its way
        time.sleep(0.05)
    running.join()
    assert result[0].status == 200 and len(result[0].body) > 10_000
    assert probes and refused == 0
    assert all(p.status == 503 and p.json() == {"ready": False, "reason": "draining"} for p in probes)
    assert srv.proc.wait(60) == 0
    messages = [r["msg"] for r in srv.log_records()]
    assert messages.index("draining") < messages.index("Shutting down")
    assert any(m.startswith("Finished server process") for m in messages)


def test_new_requests_during_a_drain_are_503(slow_model: Path, tmp_path: Path) -> None:
    srv = ServerProcess(tmp_path, "--model", str(slow_model), "--drain-s", "120")
    try:
        running, result = in_background(srv.port, 256)
        srv.wait_metric("ngif_inflight", 1)
        srv.proc.send_signal(signal.SIGTERM)
        srv.wait_for("/v2/health/ready", 503, 30)
        late = animate(srv.port, POSES["a_pose"], resolution=32)
        assert late.status == 503 and late.json()["error"]["code"] == "not_ready"
        running.join(120)
        assert result[0].status == 200
        assert srv.proc.wait(60) == 0
    finally:
        srv.stop()


def test_not_ready_animate_is_503(tmp_path: Path) -> None:
    srv = ServerProcess(tmp_path, "--model", str(tmp_path / "absent.onnx"), wait_ready=False)
    try:
        srv.wait_for("/v2/health/ready", 503, 30)
        reply = animate(srv.port, POSES["t_pose"], resolution=64)
        assert (
            reply.status == 503
            and reply.json()["error"]["code"] == "not_ready"
            and "retry-after" in reply.headers
        )
        assert call(srv.port, "GET", "/v2/models/ngif").status == 503
    finally:
        srv.stop()


def test_a_request_that_would_wait_past_its_deadline_is_refused_at_once() -> None:
    """Once a hold has been timed, a request whose expected wait (the work ahead of it and its own,
    times the measured seconds per unit of cost, plus a margin) passes its deadline is a 503 at
    once, not a 504 later;
    a cheap one behind the same queue is still admitted."""

    async def scenario() -> None:
        admission = Admission(1, 8)
        never = asyncio.get_running_loop().create_future()

        async def hold(seconds: float, timeout: float = 10.0, cost: float = 1.0) -> None:
            async with admission.slot(timeout, never, cost):
                await asyncio.sleep(seconds)

        assert admission.expected_wait(1.0) is None
        await hold(0.2)  # learns ≈ 0.2 s per unit of cost
        assert admission.seconds_per_cost is not None and 0.15 < admission.seconds_per_cost < 0.35
        running = asyncio.create_task(hold(0.3))
        while admission.inflight == 0:
            await asyncio.sleep(0)
        queued = asyncio.create_task(hold(0.01, timeout=0.8))  # ≈ 1.25 · 0.2 · (1 + 1) s: fits
        while admission.queued == 0:
            await asyncio.sleep(0)
        start = time.perf_counter()
        with pytest.raises(OverloadedError, match="past the deadline"):
            await hold(0.01, timeout=0.8, cost=2.0)  # ≈ 1.25 · 0.2 · (2 + 2) s: it would not
        assert time.perf_counter() - start < 0.05
        await asyncio.gather(running, queued, hold(0.01, timeout=0.8, cost=0.01))
        assert admission.idle

    asyncio.run(scenario())
