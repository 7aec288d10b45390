"""Work for clients that closed their connection stops: queued requests never start, running ones
stop at the next chunk, and both are logged as 499."""

from __future__ import annotations

import asyncio
import socket
from collections.abc import Callable
from pathlib import Path

from fake_model import POSES
from serve_helpers import HOST, ServerProcess, animate, animate_bytes

from ngif_serve.api.admission import Admission
from ngif_serve.engine.timing import ClientGoneError

SDF_QUERIES = 'ngif_network_queries_total{graph="sdf"}'


def test_work_for_clients_that_left_is_cancelled(
    server: ServerProcess, slow_model: Path, tmp_path: Path
) -> None:
    # What one 256³ request costs when completed (the slow model's surface is the fake model's).
    full = int(animate(server.port, POSES["walk"], resolution=256).headers["x-ngif-queries-grid"])
    srv = ServerProcess(tmp_path, "--model", str(slow_model), "--max-inflight", "1", "--max-queue", "8")
    try:
        before = srv.metric(SDF_QUERIES)  # the warm-up's
        rids = [f"walked-away-{i}" for i in range(5)]
        clients = [socket.create_connection((HOST, srv.port), timeout=10) for _ in rids]
        for client, rid in zip(clients, rids, strict=True):
            client.sendall(animate_bytes(POSES["walk"], rid, resolution=256))
        srv.wait_metric("ngif_inflight", 1)
        srv.wait_metric("ngif_queue_depth", 4)  # the slot and the queue are full; all walk away
        for client in clients:
            client.close()
        for rid in rids:
            (line,) = srv.access_records(rid, seconds=30)
            assert line["status"] == 499 and line["path"] == "/animate"
        srv.wait_metric("ngif_inflight", 0)
        srv.wait_metric("ngif_queue_depth", 0)
        assert animate(srv.port, POSES["a_pose"], resolution=64).status == 200
        served = int(animate(srv.port, POSES["a_pose"], resolution=64).headers["x-ngif-queries-grid"])
        abandoned = srv.metric(SDF_QUERIES) - before - 2 * served
        assert abandoned < full / 4, (abandoned, full)  # 5 completed would be 5 × full
        assert srv.metric('ngif_requests_total{method="POST",route="/animate",status="499"}') == 5
        assert not any(r["level"] == "ERROR" for r in srv.log_records())
    finally:
        srv.stop()


def test_a_queued_request_that_leaves_frees_its_place_at_once() -> None:
    async def scenario() -> list[str]:
        admission = Admission(1, 2)
        gone, stays, never = (asyncio.get_running_loop().create_future() for _ in range(3))
        order: list[str] = []

        async def request(name: str, abandoned: asyncio.Future) -> None:
            try:
                async with admission.slot(10.0, abandoned):
                    order.append(name)
                    await asyncio.sleep(0.05)
            except ClientGoneError:
                order.append(f"{name} left")

        async def until(condition: Callable[[], bool]) -> None:
            for _ in range(100):
                if condition():
                    return
                await asyncio.sleep(0)
            raise AssertionError("never happened")

        first = asyncio.create_task(request("first", never))
        await until(lambda: admission.inflight == 1)
        queued = [asyncio.create_task(request(n, f)) for n, f in (("gone", gone), ("stays", stays))]
        await until(lambda: admission.queued == 2)
        gone.set_result(None)
        await until(lambda: admission.queued == 1)
        assert order == ["first", "gone left"]  # left the queue before any slot came free
        await asyncio.gather(first, *queued)
        assert (admission.inflight, admission.queued) == (0, 0)
        assert admission._semaphore._value == 1  # every slot given back
        return order

    assert asyncio.run(scenario()) == ["first", "gone left", "stays"]
