"""Hostile or careless clients: bodies cut short, made-up methods, probing for paths and files."""

from __future__ import annotations

import re
import socket
from pathlib import Path

import pytest
from serve_helpers import HOST, ServerProcess, call

from ngif_serve.api.prometheus import KNOWN_METHODS
from ngif_serve.api.static_files import is_viewer_file


def send_raw(port: int, data: bytes, read: bool = True) -> bytes:
    """Send ``data`` on a fresh connection; return what comes back until the server closes (or not)."""
    with socket.create_connection((HOST, port), timeout=10) as s:
        s.sendall(data)
        if not read:
            return b""
        chunks = []
        while chunk := s.recv(65536):
            chunks.append(chunk)
        return b"".join(chunks)


def test_client_gone_mid_body_is_a_client_close_not_a_500(server: ServerProcess) -> None:
    errors_before = sum(r["level"] == "ERROR" for r in server.log_records())
    head = (
        b"POST /animate HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
        b"Content-Length: 1000\r\nX-Request-ID: gone-mid-body\r\n\r\n"
    )
    send_raw(server.port, head + b'{"pose": [0.0, 0.0,', read=False)
    (line,) = server.access_records("gone-mid-body")
    assert line["status"] == 499 and line["path"] == "/animate"
    records = server.log_records()
    assert sum(r["level"] == "ERROR" for r in records) == errors_before
    assert not any("exc" in r or "Traceback" in r["msg"] for r in records)
    text = call(server.port, "GET", "/metrics").body.decode()
    assert not re.search(r'ngif_requests_total\{method="POST",route="/animate",status="5\d\d"', text)
    assert re.search(r'ngif_requests_total\{method="POST",route="/animate",status="499"\} [1-9]', text)


def test_metrics_label_only_known_methods_and_routes(server: ServerProcess) -> None:
    for i in range(40):
        for path in (b"/animate", b"/made-up-%d" % i, b"/static/made-up-%d" % i):
            head = b"XMETHOD%d %s HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n" % (i, path)
            reply = send_raw(server.port, head)
            assert reply.startswith((b"HTTP/1.1 404", b"HTTP/1.1 405")), reply[:200]
        assert call(server.port, "GET", f"/made-up-{i}").status == 404
    text = call(server.port, "GET", "/metrics").body.decode()
    methods = set(re.findall(r'^ngif_requests_total\{method="([^"]*)"', text, re.M))
    routes = set(re.findall(r'^ngif_request\w*\{[^}]*route="([^"]*)"', text, re.M))
    assert "other" in methods and methods <= {*KNOWN_METHODS, "other"}
    known = {
        "/animate",
        "/animate/sequence",
        "/",
        "/static",
        "/metrics",
        "/openapi.json",
        "/v2/models/{name}",
    }
    assert "unmatched" in routes and routes <= {*known, "/v2/health/live", "/v2/health/ready", "unmatched"}
    assert len(text.encode()) < 100_000


def test_model_metadata_names_no_paths(server: ServerProcess, fake_model: Path) -> None:
    reply = call(server.port, "GET", "/v2/models/ngif")
    params = reply.json()["parameters"]
    assert params["file"] == fake_model.name
    assert params["metadata"]["ngif.provenance"]["data"] == "fake-data"
    assert params["metadata"]["ngif.provenance"]["subject"] == "fake"
    assert str(fake_model.parent).encode() not in reply.body
    assert b"/home/" not in reply.body and b"C:\\\\" not in reply.body


def test_unknown_model_name_is_not_echoed(server: ServerProcess) -> None:
    reply = call(server.port, "GET", "/v2/models/zz-probe-%3Cscript%3E")
    assert reply.status == 404 and reply.json()["error"]["code"] == "not_found"
    assert b"zz-probe" not in reply.body and b"script" not in reply.body


@pytest.mark.parametrize(
    "path",
    [
        "/static/.gitignore",
        "/static/package.json",
        "/static/package-lock.json",
        "/static/vendor.sh",
        "/static/",
        "/static/vendor/",
        "/static/node_modules/three/package.json",
        "/static/%2e%2e/app.py",
        "/static/..%2fapp.py",
    ],
)
def test_static_serves_only_the_viewer_files(server: ServerProcess, path: str) -> None:
    reply = call(server.port, "GET", path)
    assert reply.status == 404 and reply.json()["error"]["code"] == "not_found"


def test_viewer_files_are_still_served(server: ServerProcess) -> None:
    for name in ("viewer.js", "viewer.css", "index.html"):
        assert call(server.port, "GET", f"/static/{name}").status == 200


def test_viewer_allow_list() -> None:
    assert is_viewer_file("viewer.js") and is_viewer_file("vendor/three/build/three.module.js")
    assert is_viewer_file("vendor/three/examples/jsm/loaders/GLTFLoader.js")
    for path in ("vendor.sh", ".gitignore", "vendor/three/LICENSE", "../app.py", "vendor/../../x.js", "."):
        assert not is_viewer_file(path), path
