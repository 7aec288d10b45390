"""Every class of bad input gets a 4xx with a JSON error body, never a 5xx."""

from __future__ import annotations

import http.client
import json
import socket

import pytest
from bad_inputs import UNPARSABLE, UNPROCESSABLE, ZERO, raw_pose
from serve_helpers import HOST, ServerProcess, call


def post(server: ServerProcess, body: bytes):
    return call(server.port, "POST", "/animate", body, {"Content-Type": "application/json"})


def assert_error(reply, status: int, code: str | None = None) -> None:
    assert reply.status == status, reply.body[:500]
    assert reply.headers["content-type"].startswith("application/json")
    error = reply.json()["error"]
    assert error["message"] and (code is None or error["code"] == code)


@pytest.mark.parametrize("case", sorted(UNPROCESSABLE))
def test_unprocessable_is_422(server: ServerProcess, case: str) -> None:
    reply = post(server, UNPROCESSABLE[case])
    assert_error(reply, 422, "invalid_request")
    assert b"NaN" not in reply.body and b"Infinity" not in reply.body  # values are never echoed


@pytest.mark.parametrize("case", sorted(UNPARSABLE))
def test_unparsable_is_400(server: ServerProcess, case: str) -> None:
    assert_error(post(server, UNPARSABLE[case]), 400, "invalid_json")


def test_resolution_above_server_cap(server: ServerProcess) -> None:
    reply = post(server, json.dumps({"pose": ZERO, "resolution": 300}).encode())
    assert_error(reply, 422, "resolution_too_high")


def test_integral_float_resolution_is_an_integer(server: ServerProcess) -> None:
    """JSON Schema's ``integer`` includes 64.0, so the server takes it as 64."""
    reply = post(server, json.dumps({"pose": ZERO, "resolution": 64.0}).encode())
    assert reply.status == 200 and reply.headers["content-type"] == "model/gltf-binary"
    as_int = post(server, json.dumps({"pose": ZERO, "resolution": 64}).encode())
    assert reply.body == as_int.body
    above = post(server, json.dumps({"pose": ZERO, "resolution": 300.0}).encode())
    assert_error(above, 422, "resolution_too_high")


def test_malformed_http_is_the_documented_plain_400(server: ServerProcess) -> None:
    """Requests that are not HTTP/1.1 never reach the app: the HTTP layer answers a text/plain 400."""
    with socket.create_connection((HOST, server.port), timeout=10) as s:
        s.sendall(b"POST /animate HTTP/1.1\r\nHost: x\r\nBad Header\r\n\r\n")
        head = s.recv(4096).split(b"\r\n\r\n")[0].decode().lower()
    assert head.startswith("http/1.1 400") and "content-type: text/plain" in head


def test_error_details_point_at_the_value(server: ServerProcess) -> None:
    details = post(server, raw_pose("NaN", 40)).json()["error"]["details"]
    assert details == [{"loc": "pose.40", "type": "finite_number", "msg": "Input should be a finite number"}]


def test_oversize_body_is_413(server: ServerProcess) -> None:
    big = json.dumps({"pose": ZERO, "betas": [], "pad": "x" * 20000}).encode()
    assert_error(post(server, big), 413, "body_too_large")


def test_oversize_chunked_body_is_413(server: ServerProcess) -> None:
    conn = http.client.HTTPConnection(HOST, server.port, timeout=30)
    try:
        conn.putrequest("POST", "/animate")
        conn.putheader("Transfer-Encoding", "chunked")
        conn.endheaders()
        chunk = b"[" + b"0," * 4000
        for _ in range(5):
            conn.send(b"%x\r\n%s\r\n" % (len(chunk), chunk))
        conn.send(b"0\r\n\r\n")
        resp = conn.getresponse()
        assert resp.status == 413 and json.loads(resp.read())["error"]["code"] == "body_too_large"
    finally:
        conn.close()


def test_wrong_method_and_path_are_json(server: ServerProcess) -> None:
    assert_error(call(server.port, "GET", "/animate"), 405, "method_not_allowed")
    assert_error(call(server.port, "GET", "/nope"), 404, "not_found")


def test_server_still_healthy(server: ServerProcess) -> None:
    assert call(server.port, "GET", "/v2/health/ready").status == 200
    assert all(r["status"] < 500 for r in server.log_records() if r.get("path") == "/animate")
