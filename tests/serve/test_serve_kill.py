"""kill -9 of the server during a request: the client's connection drops (no hang), and a server
started again on the same port becomes ready and answers the next request with 200."""

from __future__ import annotations

import http.client
import signal
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from fake_model import POSES
from serve_helpers import ServerProcess, animate


def test_kill_9_mid_request_then_restart_serves(slow_model: Path, tmp_path: Path) -> None:
    srv = ServerProcess(tmp_path, "--model", str(slow_model))
    with ThreadPoolExecutor(1) as pool:
        try:
            pending = pool.submit(animate, srv.port, POSES["walk"], resolution=256)
            srv.wait_metric("ngif_inflight", 1)
            assert srv.stop(signal.SIGKILL) == -signal.SIGKILL
            with pytest.raises((http.client.RemoteDisconnected, ConnectionError)):
                pending.result(timeout=30)
        finally:
            srv.stop()
    again = ServerProcess(tmp_path, "--model", str(slow_model), port=srv.port)  # waits for ready
    try:
        assert animate(again.port, POSES["walk"], resolution=64).status == 200
    finally:
        again.stop()
