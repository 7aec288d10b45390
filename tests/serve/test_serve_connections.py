"""Idle and slow connections are bounded: headers and body have deadlines, idle keep-alive
connections are closed, and at the connection cap the one waiting longest for headers makes room,
so a normal request is served while many idle or slow connections are held open."""

from __future__ import annotations

import socket
from pathlib import Path

from serve_helpers import HOST, ServerProcess, call

HELD = 50  # connections of each kind: idle, slow headers, slow body, idle after a response
KINDS = {
    "idle": b"",
    "slow headers": b"GET /v2/health/live HTTP/1.1\r\nHost: x\r\nX-Slow: ",
    "slow body": b"POST /animate HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
    b'Content-Length: 900\r\n\r\n{"pose": [0.0, ',
    "kept alive": b"GET /v2/health/live HTTP/1.1\r\nHost: x\r\n\r\n",
}


def read_until_closed(sock: socket.socket) -> bytes | None:
    """What the server sends before it closes the connection; None if it keeps it open (timeout)."""
    chunks = []
    try:
        while chunk := sock.recv(65536):
            chunks.append(chunk)
    except TimeoutError:
        return None
    except ConnectionResetError:
        pass
    return b"".join(chunks)


def test_idle_and_slow_connections_are_closed_and_a_normal_request_served(
    fake_model: Path, tmp_path: Path
) -> None:
    srv = ServerProcess(
        tmp_path,
        *("--model", str(fake_model), "--max-connections", "120"),
        *("--header-timeout-s", "1.5", "--body-timeout-s", "1.5", "--keep-alive-s", "1"),
    )
    held: dict[str, list[socket.socket]] = {kind: [] for kind in KINDS}
    try:
        for kind, data in KINDS.items():
            for _ in range(HELD):
                sock = socket.create_connection((HOST, srv.port), timeout=10)
                sock.sendall(data)
                held[kind].append(sock)
        # 200 held, cap 120: the newest ones evicted the longest waiting; a normal client gets in.
        assert call(srv.port, "GET", "/v2/health/ready", timeout=10).status == 200
        replies = {kind: [read_until_closed(s) for s in socks] for kind, socks in held.items()}
        for kind, got in replies.items():
            assert None not in got, f"{kind}: {got.count(None)} of {HELD} never closed"
        assert all(r == b"" for r in replies["idle"] + replies["slow headers"])
        timed_out = [r for r in replies["slow body"] if r]
        assert timed_out and all(r.startswith(b"HTTP/1.1 408") and b"body_timeout" in r for r in timed_out)
        assert all(r.startswith(b"HTTP/1.1 200") for r in replies["kept alive"] if r)
        assert call(srv.port, "GET", "/v2/health/live").status == 200
        assert not any(r["level"] == "ERROR" for r in srv.log_records())
    finally:
        for socks in held.values():
            for sock in socks:
                sock.close()
        srv.stop()
