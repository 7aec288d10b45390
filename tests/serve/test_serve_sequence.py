"""``POST /animate/sequence`` on a real server: the CLI's GLB for JSON and .npz bodies, 4xx JSON for
bad motions and caps, and the admission control of ``/animate`` with a motion's summed cost."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
from fake_model import POSES
from motion_glb_reader import AnimatedGlb
from motions import arm_raise, json_motion, npz_motion
from serve_helpers import Reply, ServerProcess, animate, call
from test_animate_cli import ngif_animate

RESOLUTION = 36
OCTET = {"Content-Type": "application/octet-stream"}
JSON = {"Content-Type": "application/json"}


def post_motion(port: int, body: bytes, query: str = "", headers: dict | None = None) -> Reply:
    return call(port, "POST", f"/animate/sequence?{query}", body, headers or JSON)


def test_json_and_npz_bodies_give_the_cli_glb(
    server: ServerProcess, fake_model: Path, tmp_path: Path
) -> None:
    poses = arm_raise(3)
    motion = tmp_path / "raise.json"
    motion.write_bytes(json_motion(poses, 24))
    run = ngif_animate(motion, tmp_path / "cli.glb", "--model", fake_model, "--resolution", RESOLUTION)
    assert run.returncode == 0, run.stderr
    cli = (tmp_path / "cli.glb").read_bytes()

    from_json = post_motion(server.port, motion.read_bytes(), f"resolution={RESOLUTION}")
    assert from_json.status == 200 and from_json.headers["content-type"] == "model/gltf-binary"
    assert from_json.headers["x-ngif-frames"] == "3" and from_json.headers["x-ngif-fps"] == "24"
    assert from_json.body == cli
    npz = npz_motion(poses=poses, mocap_framerate=np.array(24.0))
    assert post_motion(server.port, npz, f"resolution={RESOLUTION}&up=y", OCTET).body == cli
    z_up = post_motion(server.port, npz, f"resolution={RESOLUTION}", OCTET).body  # AMASS's default
    json_z = json_motion(poses, 24, up="z")
    assert z_up != cli and post_motion(server.port, json_z, f"resolution={RESOLUTION}").body == z_up
    assert post_motion(server.port, json_z, f"resolution={RESOLUTION}&up=y").body == cli

    picked = post_motion(server.port, npz, f"resolution={RESOLUTION}&every=2&frames=0:3", OCTET)
    assert picked.status == 200 and picked.headers["x-ngif-fps"] == "12"
    assert len(AnimatedGlb(picked.body).frame_nodes) == 2


BAD = {
    "unknown layout": (npz_motion(poses=np.zeros((2, 99)), mocap_framerate=30.0), "", 422, "invalid_motion"),
    "NaN": (json_motion(np.full((2, 72), np.nan), 30), "", 422, "invalid_motion"),
    "wrong shape": (json_motion(np.zeros((2, 70)), 30), "", 422, "invalid_motion"),
    "garbage": (b"\x89PNG not a motion", "", 422, "invalid_motion"),
    "empty selection": (json_motion(np.zeros((2, 72)), 30), "frames=5:", 422, "invalid_motion"),
    "resolution over the cap": (
        json_motion(np.zeros((1, 72)), 30),
        "resolution=512",
        422,
        "resolution_too_high",
    ),
    "resolution not a number": (json_motion(np.zeros((1, 72)), 30), "resolution=big", 422, "invalid_request"),
    "every zero": (json_motion(np.zeros((1, 72)), 30), "every=0", 422, "invalid_request"),
    "up unknown": (json_motion(np.zeros((1, 72)), 30), "up=x", 422, "invalid_request"),
    "JSON up unknown": (json_motion(np.zeros((1, 72)), 30, up="-z"), "", 422, "invalid_motion"),
    "no surface": (json_motion(np.full((1, 72), 3.1), 30), "resolution=32", 422, "empty_surface"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_motions_are_4xx_json(server: ServerProcess, name: str) -> None:
    body, query, status, code = BAD[name]
    reply = post_motion(server.port, body, query)
    assert reply.status == status and reply.headers["content-type"] == "application/json", reply.body[:300]
    error = reply.json()["error"]
    assert error["code"] == code and "\n" not in error["message"]


def test_frame_and_size_caps_are_413(fake_model: Path, tmp_path: Path) -> None:
    srv = ServerProcess(
        tmp_path, "--model", str(fake_model), "--max-frames", "3", "--max-sequence-bytes", "20000"
    )
    try:
        reply = post_motion(srv.port, npz_motion(poses=np.zeros((4, 72)), mocap_framerate=30.0), "", OCTET)
        assert reply.status == 413 and reply.json()["error"]["code"] == "too_many_frames"
        assert "4 frames" in reply.json()["error"]["message"]
        ok = post_motion(
            srv.port, npz_motion(poses=np.zeros((4, 72)), mocap_framerate=30.0), "every=2&resolution=32"
        )
        assert ok.status == 200  # 2 frames once every second one is kept
        big = post_motion(srv.port, json_motion(np.zeros((80, 72)), 30))
        assert big.status == 413 and big.json()["error"]["code"] == "body_too_large"
    finally:
        srv.stop()
    assert not [r for r in srv.log_records() if r["level"] == "ERROR"]


def test_a_long_motion_is_refused_while_single_poses_are_served(slow_model: Path, tmp_path: Path) -> None:
    """One slot: a short motion holds it; a motion whose summed frames could not be done by the
    deadline is refused at once (503), while a single pose waits its turn and is served."""
    srv = ServerProcess(
        tmp_path, "--model", str(slow_model), "--max-inflight", "1", "--max-queue", "4", "--deadline-s", "30"
    )
    try:
        assert animate(srv.port, POSES["walk"], resolution=64).status == 200  # measures seconds per cost
        replies: list[Reply] = []
        short = json_motion(arm_raise(6), 30)
        running = threading.Thread(
            target=lambda: replies.append(post_motion(srv.port, short, "resolution=128"))
        )
        running.start()
        srv.wait_metric("ngif_inflight", 1)
        long = post_motion(srv.port, json_motion(np.zeros((600, 72)), 30), "resolution=256")
        assert long.status == 503 and long.json()["error"]["code"] == "overloaded", long.body
        assert "expected done in" in long.json()["error"]["message"]
        single = animate(srv.port, POSES["walk"], resolution=32)
        running.join(120)
        assert single.status == 200 and replies[0].status == 200
    finally:
        srv.stop()
