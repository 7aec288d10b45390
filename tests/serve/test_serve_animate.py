"""POST /animate against a real server: GLB content, headers, validator, concurrency, metadata, logs."""

from __future__ import annotations

import json
import re
import struct
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import trimesh
from fake_model import POSES, write_fake_model
from serve_helpers import ServerProcess, animate, call, decode_glb, validate_glb

STAGES = ("queue", "joints", "grid", "grid_net", "mc", "normals", "glb", "total")


@pytest.mark.parametrize("pose", sorted(POSES))
def test_animate_poses(server: ServerProcess, pose: str) -> None:
    reply = animate(server.port, POSES[pose], resolution=96, transl=[0.3, 0.0, -0.2], betas=[0.5])
    assert reply.status == 200, reply.body[:300]
    assert reply.headers["content-type"] == "model/gltf-binary"
    mesh = decode_glb(reply.body)
    assert len(mesh.faces) == int(reply.headers["x-ngif-faces"]) > 1000
    assert mesh.is_watertight and mesh.volume > 0.03
    np.testing.assert_allclose(np.linalg.norm(mesh.vertex_normals, axis=1), 1, atol=1e-5)
    geometric = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).vertex_normals
    assert np.median((mesh.vertex_normals * geometric).sum(axis=1)) > 0.95  # outward, agrees with the faces
    timing = dict(re.findall(r"(\w+);dur=([\d.]+)", reply.headers["server-timing"]))
    assert set(STAGES) <= set(timing)
    queries = int(reply.headers["x-ngif-queries"])
    assert queries == int(reply.headers["x-ngif-queries-grid"]) + int(reply.headers["x-ngif-queries-normals"])
    assert queries < int(reply.headers["x-ngif-queries-dense"])


def test_pose_forms_and_translation(server: ServerProcess) -> None:
    flat = POSES["walk"]
    nested = [flat[i : i + 3] for i in range(0, 72, 3)]
    a = decode_glb(animate(server.port, flat, resolution=64).body)
    b = decode_glb(animate(server.port, nested, resolution=64).body)
    c = decode_glb(animate(server.port, flat, resolution=64, transl=[1.0, 2.0, 3.0]).body)
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_allclose(c.bounds.mean(axis=0) - a.bounds.mean(axis=0), [1, 2, 3], atol=0.03)


def test_mesh_normals_choice_needs_no_network_queries(server: ServerProcess) -> None:
    reply = animate(server.port, POSES["a_pose"], resolution=64, normals="mesh")
    assert reply.status == 200
    assert reply.headers["x-ngif-queries-normals"] == "0"
    np.testing.assert_allclose(np.linalg.norm(decode_glb(reply.body).vertex_normals, axis=1), 1, atol=1e-5)


def test_khronos_validator_accepts_the_glb(server: ServerProcess, tmp_path: Path) -> None:
    for normals in ("network", "mesh"):
        reply = animate(server.port, POSES["turned_sitting"], resolution=128, normals=normals)
        (tmp_path / f"{normals}.glb").write_bytes(reply.body)
        report = validate_glb(tmp_path / f"{normals}.glb")
        assert report["errors"] == 0, report["messages"]


def test_concurrent_requests_get_their_own_mesh(server: ServerProcess) -> None:
    names = ["walk", "turned_sitting", "a_pose", "walk"]
    solo = {n: animate(server.port, POSES[n], resolution=64).body for n in set(names)}
    with ThreadPoolExecutor(len(names)) as pool:
        replies = list(pool.map(lambda n: animate(server.port, POSES[n], resolution=64), names))
    for name, reply in zip(names, replies, strict=True):
        assert reply.status == 200
        np.testing.assert_array_equal(decode_glb(reply.body).vertices, decode_glb(solo[name]).vertices)


def test_empty_surface_is_a_documented_422(server: ServerProcess) -> None:
    pose = POSES["t_pose"].copy()
    pose[5] = 3.5  # beyond what the (fake) model was trained on: its surface vanishes
    reply = animate(server.port, pose, resolution=64)
    assert reply.status == 422
    assert reply.json()["error"]["code"] == "empty_surface"


def test_model_metadata(server: ServerProcess) -> None:
    meta = call(server.port, "GET", "/v2/models/ngif").json()
    assert meta["name"] == "ngif" and meta["versions"] == ["0.0.0+fake"]
    assert [t["name"] for t in meta["inputs"]] == ["points", "pose", "betas", "transl"]
    assert meta["inputs"][0]["shape"] == [-1, 3]
    assert len(meta["parameters"]["metadata"]["ngif.joint_names"]) == 24
    missing = call(server.port, "GET", "/v2/models/other")
    assert missing.status == 404 and missing.json()["error"]["code"] == "not_found"


def test_metrics_and_json_logs_with_request_id(server: ServerProcess) -> None:
    reply = call(
        server.port,
        "POST",
        "/animate",
        {"pose": POSES["a_pose"], "resolution": 64},
        {"X-Request-ID": "trace-abc.123"},
    )
    assert reply.status == 200 and reply.headers["x-request-id"] == "trace-abc.123"
    text = call(server.port, "GET", "/metrics").body.decode()
    assert re.search(r'ngif_requests_total\{method="POST",route="/animate",status="200"\} [1-9]', text)
    for stage in STAGES:
        assert f'ngif_animate_stage_seconds_count{{stage="{stage}"}}' in text
    assert "ngif_queue_depth 0.0" in text and "ngif_model_ready 1.0" in text
    assert re.search(r'ngif_network_queries_total\{graph="sdf"\} [1-9]', text)
    records = server.log_records()  # every line is JSON
    mine = [r for r in records if r["request_id"] == "trace-abc.123"]
    assert any(r["path"] == "/animate" and r["status"] == 200 for r in mine)


def test_openapi_documents_the_body(server: ServerProcess) -> None:
    spec = call(server.port, "GET", "/openapi.json").json()
    op = spec["paths"]["/animate"]["post"]
    schema = op["requestBody"]["content"]["application/json"]["schema"]
    assert schema["additionalProperties"] is False and "pose" in schema["required"]
    assert {"200", "400", "413", "422", "503", "504"} <= set(op["responses"])
    assert "text/plain" in op["responses"]["400"]["description"]  # the HTTP layer's own 400


def _resolution_schema(port: int) -> dict:
    spec = call(port, "GET", "/openapi.json").json()
    body = spec["paths"]["/animate"]["post"]["requestBody"]["content"]["application/json"]["schema"]
    return body["properties"]["resolution"]


def _glb_extras(glb: bytes) -> dict:
    (length,) = struct.unpack_from("<I", glb, 12)
    return json.loads(glb[20 : 20 + length])["asset"]["extras"]


def test_openapi_publishes_the_resolution_cap_in_force(
    server: ServerProcess, fake_model: Path, tmp_path: Path
) -> None:
    default = _resolution_schema(server.port)
    assert default["type"] == "integer" and default["maximum"] == 256 and default["default"] == 256
    assert default["minimum"] == 32 and not {"ge", "le"} & set(default)  # JSON Schema's keywords only
    srv = ServerProcess(tmp_path, "--model", str(fake_model), "--max-resolution", "96")
    try:
        capped = _resolution_schema(srv.port)
        assert capped["maximum"] == 96 and capped["default"] == 96
        reply = animate(srv.port, POSES["walk"])  # the default resolution is the lower cap
        assert reply.status == 200 and _glb_extras(reply.body)["resolution"] == 96
        assert animate(srv.port, POSES["walk"], resolution=128).status == 422
    finally:
        srv.stop()


def test_absent_betas_are_the_subjects(model_dir: Path, tmp_path: Path) -> None:
    """A request without betas gets the model's ``ngif.default_betas``, not zeros."""
    subject = (1.5, -2.0) + (0.0,) * 8  # the fake's height and girth
    model = write_fake_model(model_dir / "subject.onnx", default_betas=subject)
    proc = ServerProcess(tmp_path, "--model", str(model))
    try:
        absent, given, zero = (
            animate(proc.port, POSES["a_pose"], resolution=64, **betas)
            for betas in ({}, {"betas": list(subject)}, {"betas": []})
        )
    finally:
        proc.stop()
    assert absent.status == given.status == zero.status == 200
    assert absent.body == given.body != zero.body
