"""The worst case is bounded: a mesh over --max-faces is a 422 JSON with the reason, before its
normals are computed or it is encoded (a request past --deadline-s is a 504: test_serve_admission)."""

from __future__ import annotations

from pathlib import Path

from fake_model import POSES
from serve_helpers import ServerProcess, animate

NORMAL_QUERIES = 'ngif_network_queries_total{graph="normals"}'


def test_a_mesh_over_the_face_cap_is_422(fake_model: Path, tmp_path: Path) -> None:
    srv = ServerProcess(tmp_path, "--model", str(fake_model), "--max-faces", "3000")
    try:
        small = animate(srv.port, POSES["walk"], resolution=32)
        assert small.status == 200 and int(small.headers["x-ngif-faces"]) <= 3000
        normals_before = srv.metric(NORMAL_QUERIES)
        big = animate(srv.port, POSES["walk"], resolution=128)
        assert big.status == 422 and big.headers["content-type"] == "application/json"
        error = big.json()["error"]
        assert error["code"] == "mesh_too_large" and "cap of 3000" in error["message"]
        assert srv.metric(NORMAL_QUERIES) == normals_before  # stopped before the normal network
    finally:
        srv.stop()
