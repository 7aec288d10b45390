"""``ngif-animate`` on a real (fake) ONNX model: one visible mesh per time step, valid glTF, frames
equal to ``POST /animate`` of the same pose, one-line errors and atomic output."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from motion_glb_reader import AnimatedGlb
from motions import arm_raise, json_motion, npz_motion
from serve_helpers import ServerProcess, animate, validate_glb

RESOLUTION = 40
FRAMES = 4
FPS = 8.0


def ngif_animate(*args: str | Path) -> subprocess.CompletedProcess:
    cli = [sys.executable, "-c", "from ngif_serve.animate_cli import main; raise SystemExit(main())"]
    return subprocess.run([*cli, *map(str, args)], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def motion_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An SMPL-H .npz of FRAMES frames (hands zero)."""
    poses = np.zeros((FRAMES, 156))
    poses[:, :72] = arm_raise(FRAMES)
    trans = np.stack([np.linspace(0, 0.3, FRAMES), np.zeros(FRAMES), np.zeros(FRAMES)], axis=1)
    path = tmp_path_factory.mktemp("motion") / "raise.npz"
    path.write_bytes(npz_motion(poses=poses, trans=trans, mocap_framerate=np.array(FPS)))
    return path


@pytest.fixture(scope="module")
def cli_glb(motion_file: Path, fake_model: Path) -> bytes:
    """The y-up GLB of ``motion_file`` (its poses are y-up, as ``POST /animate`` takes them)."""
    out = motion_file.with_suffix(".glb")
    run = ngif_animate(motion_file, out, "--model", fake_model, "--resolution", RESOLUTION, "--up", "y")
    assert run.returncode == 0, run.stderr
    assert "4 frames at 8 fps" in run.stdout and "KiB per frame" in run.stdout
    assert "4/4" in run.stderr  # the progress bar
    return out.read_bytes()


def test_one_visible_mesh_per_time_step_and_valid(cli_glb: bytes, tmp_path: Path) -> None:
    glb = AnimatedGlb(cli_glb)
    assert len(glb.frame_nodes) == FRAMES
    assert glb.doc["asset"]["extras"]["fps"] == FPS
    for i in range(FRAMES):
        assert glb.visible_at((i + 0.5) / FPS) == [i]
        assert glb.visible_at(i / FPS) == [i]  # a step starts on its key
    assert glb.visible_at(FRAMES / FPS) == [FRAMES - 1]  # the end shows the last frame
    path = tmp_path / "motion.glb"
    path.write_bytes(cli_glb)
    report = validate_glb(path)
    assert report["errors"] == 0 and report["warnings"] == 0, report["messages"]


def test_frames_equal_the_animate_mesh_of_the_same_pose(cli_glb: bytes, server: ServerProcess) -> None:
    glb = AnimatedGlb(cli_glb)
    poses = arm_raise(FRAMES)
    moved = []
    for i in range(FRAMES):
        transl = [0.3 * i / (FRAMES - 1), 0.0, 0.0]
        reply = animate(server.port, poses[i].tolist(), transl=transl, resolution=RESOLUTION)
        assert reply.status == 200
        (mesh,) = trimesh.load(io.BytesIO(reply.body), file_type="glb", process=False).geometry.values()
        frame = glb.frame(i)
        step = glb.doc["nodes"][glb.doc["nodes"][glb.frame_nodes[i]]["children"][0]]["scale"][0]
        np.testing.assert_array_equal(frame.faces, mesh.faces)
        np.testing.assert_allclose(frame.vertices, mesh.vertices, rtol=0, atol=step / 2 + 1e-6)
        np.testing.assert_allclose(frame.normals, mesh.vertex_normals, rtol=0, atol=0.5 / 127 + 1e-4)
        moved.append(frame.vertices.mean(axis=0))
    assert np.linalg.norm(moved[-1] - moved[0]) > 0.2  # the frames differ (translation, arm)


def test_every_and_frames_select(motion_file: Path, fake_model: Path, tmp_path: Path) -> None:
    out = tmp_path / "picked.glb"
    run = ngif_animate(
        motion_file, out, "--model", fake_model, "--resolution", 32, "--every", 2, "--frames", "1:"
    )
    assert run.returncode == 0, run.stderr
    glb = AnimatedGlb(out.read_bytes())
    assert len(glb.frame_nodes) == 2 and glb.doc["asset"]["extras"]["fps"] == FPS / 2


def test_an_amass_npz_stands_up_by_default(fake_model: Path, tmp_path: Path) -> None:
    """Standing z-up (root +90° about x, the pelvis 0.9 m above the floor): y-up by default, as a
    JSON motion that says ``"up": "z"``; taken as y-up (``--up y``) it lies along z."""
    poses = arm_raise(2)
    poses[:, 0] = np.pi / 2
    trans = [[0.0, 0.0, 0.9]] * 2
    (tmp_path / "z.npz").write_bytes(npz_motion(poses=poses, trans=trans, mocap_framerate=np.array(FPS)))
    (tmp_path / "z.json").write_bytes(json_motion(poses, FPS, trans=trans, up="z"))
    extents = {}
    for name, extra in (("z.npz", ()), ("z.json", ()), ("z.npz", ("--up", "y"))):
        out = tmp_path / f"{name}{''.join(extra)}.glb"
        run = ngif_animate(tmp_path / name, out, "--model", fake_model, "--resolution", 32, *extra)
        assert run.returncode == 0, run.stderr
        vertices = AnimatedGlb(out.read_bytes()).frame(0).vertices
        extents[out.name] = (np.ptp(vertices, axis=0), out.read_bytes())
    standing, as_json, lying = extents.values()
    assert standing[0][1] > 1.5 and standing[0][2] < 0.6, standing[0]  # the head ~1.7 m above the feet
    assert lying[0][2] > 1.5 and lying[0][1] < 0.6, lying[0]
    assert as_json[1] == standing[1]


def test_bad_up_is_one_line(motion_file: Path, fake_model: Path, tmp_path: Path) -> None:
    run = ngif_animate(motion_file, tmp_path / "o.glb", "--model", fake_model, "--up", "x")
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert "--up: invalid choice: 'x'" in run.stderr


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (npz_motion(poses=np.zeros((2, 99)), mocap_framerate=30.0), "unknown pose layout"),
        (json_motion(np.full((2, 72), np.nan), 30), "NaN"),
        (b"not a motion", "not valid JSON"),
    ],
)
def test_bad_motion_is_one_line_and_leaves_the_output(
    content: bytes, expected: str, fake_model: Path, tmp_path: Path
) -> None:
    motion = tmp_path / "bad.npz"
    motion.write_bytes(content)
    out = tmp_path / "kept.glb"
    out.write_bytes(b"previous")
    run = ngif_animate(motion, out, "--model", fake_model)
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ngif-animate: error:") and expected in lines[0], (
        run.stderr
    )
    assert out.read_bytes() == b"previous" and [p.name for p in tmp_path.iterdir()] == ["bad.npz", "kept.glb"]


def test_missing_model_and_file_are_one_line(motion_file: Path, tmp_path: Path) -> None:
    for args in (
        [tmp_path / "none.npz", tmp_path / "o.glb"],
        [motion_file, tmp_path / "o.glb", "--model", tmp_path / "x.onnx"],
    ):
        run = ngif_animate(*args)
        assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1, run.stderr
        assert "Traceback" not in run.stderr
