"""The Ray paths on a local Ray instance on loopback: the Ray Data batch writes the CLI's GLBs, and
the Ray Serve deployment (2 replicas) answers ``/animate/sequence`` with them, frame for frame."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from motion_glb_reader import AnimatedGlb
from motions import arm_raise, json_motion, npz_motion
from serve_helpers import HOST, REPO, call, free_port
from test_animate_cli import ngif_animate

if os.environ.get("CI"):
    import ray  # the [ray] extra is part of the test install (scripts/test.sh)
else:
    ray = pytest.importorskip("ray", reason="the [ray] extra is not installed")

RESOLUTION = 36
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address=HOST, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def motions(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """An SMPL-X .npz of 4 frames and a JSON motion of 3."""
    folder = tmp_path_factory.mktemp("motions")
    smplx = np.zeros((4, 165))
    smplx[:, :66] = arm_raise(4)[:, :66]
    (folder / "smplx.npz").write_bytes(npz_motion(poses=smplx, mocap_frame_rate=np.array(30.0)))
    (folder / "raise.json").write_bytes(
        json_motion(arm_raise(3)[::-1], 12, trans=[[0, 0.1 * i, 0] for i in range(3)])
    )
    return [folder / "smplx.npz", folder / "raise.json"]


@pytest.fixture(scope="module")
def cli_glbs(motions: list[Path], fake_model: Path) -> dict[str, bytes]:
    out = {}
    for motion in motions:
        glb = motion.with_suffix(".cli.glb")
        run = ngif_animate(motion, glb, "--model", fake_model, "--resolution", RESOLUTION)
        assert run.returncode == 0, run.stderr
        out[motion.stem] = glb.read_bytes()
    return out


def assert_same_frames(got: bytes, expected: bytes) -> None:
    ours, theirs = AnimatedGlb(got), AnimatedGlb(expected)
    assert len(ours.frame_nodes) == len(theirs.frame_nodes) > 1
    for i in range(len(theirs.frame_nodes)):
        a, b = ours.frame(i), theirs.frame(i)
        np.testing.assert_array_equal(a.faces, b.faces, err_msg=f"frame {i}")
        np.testing.assert_array_equal(a.vertices, b.vertices, err_msg=f"frame {i}")
        np.testing.assert_array_equal(a.normals, b.normals, err_msg=f"frame {i}")
    assert got == expected


def test_batch_writes_the_cli_glbs(
    local_ray: None, motions: list[Path], fake_model: Path, cli_glbs: dict[str, bytes], tmp_path: Path
) -> None:
    from ngif_ray.batch import BatchJob, run_batch

    written = run_batch(BatchJob(motions, tmp_path / "out", fake_model, RESOLUTION, workers=2))
    assert [p.name for p in written] == ["smplx.glb", "raise.glb"]
    for path in written:
        assert_same_frames(path.read_bytes(), cli_glbs[path.stem])


SELECTION = ("--frames", "1:4", "--every", "2", "--up", "y")  # frames 1 and 3 of 4, taken y-up


def test_batch_selects_frames_as_the_cli(
    local_ray: None, motions: list[Path], fake_model: Path, tmp_path: Path
) -> None:
    """``--frames A:B``, ``--every K`` and ``--up`` mean to the batch what they mean to ngif-animate."""
    from ngif_ray.batch import main

    smplx, common = motions[0], ("--model", fake_model, "--resolution", RESOLUTION, *SELECTION)
    run = ngif_animate(smplx, tmp_path / "cli.glb", *common)
    assert run.returncode == 0, run.stderr
    assert main([str(a) for a in (smplx, "--out-dir", tmp_path / "out", *common)]) == 0
    glb = (tmp_path / "out" / "smplx.glb").read_bytes()
    assert AnimatedGlb(glb).doc["asset"]["extras"]["fps"] == 15
    assert_same_frames(glb, (tmp_path / "cli.glb").read_bytes())


@pytest.mark.parametrize(
    ("selection", "expected"),
    [(("--frames", "a:b"), "--frames: frames: expected A:B"), (("--frames", "9:"), "no frames in 9: of 4")],
)
def test_batch_bad_selection_is_one_line(
    motions: list[Path],
    fake_model: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture,
    selection: tuple[str, str],
    expected: str,
) -> None:
    from ngif_ray.batch import main

    argv = [str(motions[0]), "--out-dir", str(tmp_path), "--model", str(fake_model), *selection]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's usage error
        code = exc.code
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("ngif-ray-batch: error:"), lines
    assert expected in lines[0] and not list(tmp_path.iterdir())


def test_serve_replicas_answer_with_the_cli_glb(
    local_ray: None, motions: list[Path], fake_model: Path, cli_glbs: dict[str, bytes]
) -> None:
    from ray import serve

    from ngif_ray.serve import app_builder

    port = free_port()
    serve.start(http_options={"host": HOST, "port": port})
    try:
        serve.run(app_builder({"replicas": "2", "model": str(fake_model), "threads": "1"}), route_prefix="/")
        (status,) = serve.status().applications.values()
        (replicas,) = status.deployments.values()
        assert replicas.replica_states.get("RUNNING") == 2
        end = time.monotonic() + 120
        while sum(call(port, "GET", "/v2/health/ready").status == 200 for _ in range(6)) < 6:
            assert time.monotonic() < end, "replicas never ready"
            time.sleep(0.2)
        for motion in motions:
            content = {
                "Content-Type": "application/json" if motion.suffix == ".json" else "application/octet-stream"
            }
            reply = call(
                port, "POST", f"/animate/sequence?resolution={RESOLUTION}", motion.read_bytes(), content
            )
            assert reply.status == 200, reply.body[:300]
            assert_same_frames(reply.body, cli_glbs[motion.stem])
        bad = call(port, "POST", "/animate/sequence", b'{"fps": 30, "poses": [[1, 2]]}')
        assert bad.status == 422 and bad.json()["error"]["code"] == "invalid_motion"
    finally:
        serve.shutdown()


def test_the_documented_rayservice_names_a_working_builder() -> None:
    """docs/motions.md's RayService: its import path and arguments build the deployment."""
    import importlib
    import re

    import yaml
    from ray.serve import Application

    text = (REPO / "docs" / "motions.md").read_text()
    service = yaml.safe_load(re.search(r"```yaml\n(.*?)```", text, re.S).group(1))
    (application,) = yaml.safe_load(service["spec"]["serveConfigV2"])["applications"]
    module, _, name = application["import_path"].partition(":")
    built = getattr(importlib.import_module(module), name)(application["args"])
    assert isinstance(built, Application)
    assert service["spec"]["rayClusterConfig"]["rayVersion"] == ray.__version__
