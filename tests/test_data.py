"""Data pipeline: sample correctness, layout round trips, resume, atomic writes, bad input."""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from ngif_serve.engine.atomic import atomic_path
from ngif_train.data.convert import convert_clothseq
from ngif_train.data.layout import SubjectDir
from ngif_train.data.prepare import prepare_subject
from ngif_train.data.samples import FrameSamples
from ngif_train.data.sdf import winding_number
from ngif_train.data.synthesize import synthesize_subject
from ngif_train.errors import DataError


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("ngif-data")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=timeout)


def test_sdf_signs_agree_with_an_independent_inside_test(tiny_subject: Path) -> None:
    subject = SubjectDir(tiny_subject)
    for frame in subject.frames():
        s = FrameSamples.load(subject.sample_path(frame))
        scan = subject.read_scan(frame)
        clear = np.abs(s.sdf) > 1e-3  # signs within a millimetre of the surface are ill-posed
        inside = winding_number(s.points[clear], scan) > 0.5  # exact winding number, not the fast one
        assert np.mean(inside == (s.sdf[clear] < 0)) > 0.999
        assert 0.1 < np.mean(s.sdf < 0) < 0.7
        d = trimesh.proximity.closest_point(scan, s.points[:200])[1]
        assert np.allclose(np.abs(s.sdf[:200]), d, rtol=0.01, atol=1e-4)  # trimesh is approximate


def test_samples_are_consistent_with_the_body_and_pose(tiny_subject: Path, tiny_counts) -> None:
    subject = SubjectDir(tiny_subject)
    params, body = subject.read_params(), subject.read_body()
    frame = subject.frames()[1]
    s = FrameSamples.load(subject.sample_path(frame))
    i = params.index(frame)
    assert np.allclose(s.pose, params.poses[i], atol=1e-6) and np.allclose(
        s.transl, params.trans[i], atol=1e-6
    )
    assert np.allclose(s.body_weights.sum(1), 1.0, atol=1e-5)
    posed, joints = body.pose(params.poses[i], params.trans[i])
    assert np.allclose(s.joints, joints[0], atol=1e-5)
    d = trimesh.proximity.closest_point(
        trimesh.Trimesh(posed[0], body.faces, process=False), s.body_points[:300]
    )[1]
    assert d.max() < 1e-5
    assert np.allclose(np.linalg.norm(s.surface_normals, axis=1), 1.0, atol=1e-4)
    half = len(s.sigma) // 2
    assert np.all(s.sigma[:half] == np.float32(0.01)) and np.all(s.sigma[half:] == np.float32(0.1))
    assert len(s.points) == tiny_counts.near and len(s.surface_points) == tiny_counts.surface


def test_prepare_resumes_and_keeps_finished_frames(tiny_subject: Path, tmp_path: Path, tiny_counts) -> None:
    root = tmp_path / "copy"
    shutil.copytree(tiny_subject, root)
    subject = SubjectDir(root)
    frames = subject.frames()
    before = {f: subject.sample_path(f).stat().st_mtime_ns for f in frames}
    assert prepare_subject(root, counts=tiny_counts, workers=1, progress=False).written == 0
    subject.sample_path(frames[0]).unlink()
    assert prepare_subject(root, counts=tiny_counts, workers=1, progress=False).written == 1
    assert all(subject.sample_path(f).stat().st_mtime_ns == before[f] for f in frames[1:])
    a = FrameSamples.load(subject.sample_path(frames[0]))
    b = FrameSamples.load(tiny_subject / "samples" / f"{frames[0]}.npz")
    assert np.array_equal(a.points, b.points)  # the same frame gets the same samples on a rerun


def test_atomic_path_leaves_nothing_on_failure(tmp_path: Path) -> None:
    target = tmp_path / "out.npz"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("killed")
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.npz"]
    with atomic_path(target) as tmp:
        tmp.write_bytes(b"new")
    mask = os.umask(0o022)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask  # not mkstemp's private 0600


def _finished(root: Path) -> list[Path]:
    """Sample files under their final names (temporary files start with a dot)."""
    return [p for p in (root / "samples").glob("*.npz") if not p.name.startswith(".")]


@pytest.mark.slow
def test_kill_during_prepare_corrupts_nothing_and_rerun_completes(tiny_subject: Path, tmp_path: Path) -> None:
    root = tmp_path / "killed"
    shutil.copytree(tiny_subject, root)
    shutil.rmtree(root / "samples")
    exe = Path(sys.executable).with_name("ngif-data")
    proc = subprocess.Popen(
        [str(exe), "prepare", str(root), "--workers", "2", "--quiet"],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not _finished(root):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    for path in _finished(root):
        FrameSamples.load(path)  # every file under a final name is whole
    r = _cli("prepare", str(root), "--quiet")
    assert r.returncode == 0, r.stderr
    assert len(_finished(root)) == len(SubjectDir(root).frames())
    assert not [p for p in (root / "samples").iterdir() if p.name.startswith(".")]


def _break(root: Path, how: str) -> str:
    """Damage a copy of a subject one way; return the file name the error must mention."""
    subject = SubjectDir(root)
    frame = subject.frames()[-1]
    if how == "empty mesh":
        subject.scan_path(frame).write_bytes(
            b"ply\nformat ascii 1.0\nelement vertex 0\nelement face 0\nend_header\n"
        )
        return subject.scan_path(frame).name
    if how == "broken mesh":
        subject.scan_path(frame).write_bytes(b"\x00garbage" * 10)
        return subject.scan_path(frame).name
    if how == "missing scan":
        subject.scan_path(frame).unlink()
        return subject.scan_path(frame).name
    a = dict(np.load(subject.params_path))
    if how == "nan pose":
        a["poses"][0, 5] = np.nan
    elif how == "frame count":
        a["trans"] = a["trans"][:-1]
    subject.params_path.write_bytes(b"")
    np.savez(subject.params_path, **a)
    return subject.params_path.name


@pytest.mark.parametrize(
    "how",
    [
        *(pytest.param(how, marks=pytest.mark.slow) for how in ("empty mesh", "broken mesh", "missing scan")),
        "nan pose",
        pytest.param("frame count", marks=pytest.mark.slow),
    ],
)
def test_bad_input_stops_with_one_line_and_keeps_earlier_outputs(
    tiny_subject: Path, tmp_path: Path, how: str
) -> None:
    root = tmp_path / "bad"
    shutil.copytree(tiny_subject, root)
    for p in list((root / "samples").glob("*.npz"))[1:]:
        p.unlink()
    kept = next((root / "samples").glob("*.npz"))
    kept_bytes = kept.read_bytes()
    if how in ("empty mesh", "broken mesh"):
        (root / "samples" / f"{SubjectDir(root).frames()[-1]}.npz").unlink(missing_ok=True)
    name = _break(root, how)
    r = _cli("prepare", str(root), "--quiet", "--workers", "1")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ngif-data: error:") and name in lines[0], r.stderr
    assert kept.read_bytes() == kept_bytes


@pytest.mark.slow
def test_poses_file_gives_ground_truth_scans(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    poses = np.zeros((2, 156))  # AMASS SMPL-H layout: the hands are dropped
    poses[:, 3:66] = rng.normal(0, 0.2, (2, 63))
    path = tmp_path / "mine.npz"
    np.savez(path, poses=poses, trans=np.zeros((2, 3)), betas=np.zeros(16))
    root = tmp_path / "from_file"
    r = _cli("synth", "--out", str(root), "--poses", str(path), "--quiet", "--workers", "1")
    assert r.returncode == 0, r.stderr
    subject = SubjectDir(root)
    assert subject.frames() == ("mine_0000", "mine_0001") and subject.read_split().test == ("mine",)
    assert np.allclose(subject.read_params().poses[:, :66], poses[:, :66])
    assert subject.read_scan("mine_0001").is_watertight
    np.savez(path, poses=np.full((2, 72), np.nan))
    r = _cli("synth", "--out", str(tmp_path / "nan"), "--poses", str(path), "--quiet")
    assert r.returncode == 2 and "mine.npz" in r.stderr and "non-finite" in r.stderr


def test_synth_refuses_to_mix_subjects(tiny_subject: Path) -> None:
    r = _cli("synth", "--out", str(tiny_subject), "--motions", "squat_00", "--frames", "2", "--quiet")
    assert r.returncode == 2 and "different subject" in r.stderr


def test_synth_adds_the_frames_of_a_grown_library_and_keeps_the_rest(tmp_path: Path) -> None:
    root = tmp_path / "grown"
    synthesize_subject(root, motions=("walk_00",), frames_per_motion=2, workers=1, progress=False)
    subject = SubjectDir(root)
    kept = subject.scan_path("walk_00_001").stat().st_mtime_ns
    report = synthesize_subject(
        root, motions=("walk_00", "walk_twist_00"), frames_per_motion=2, workers=1, progress=False
    )
    assert report.written == 2 and subject.scan_path("walk_00_001").stat().st_mtime_ns == kept
    assert subject.read_split().train == ("walk_00", "walk_twist_00")
    assert len(subject.frames()) == 4 and subject.read_scan("walk_twist_00_001").is_watertight


def _clothseq_example(tmp_path: Path, n: int = 4) -> Path:
    style = tmp_path / "ShirtPants"
    (style / "scans").mkdir(parents=True)
    for k in range(n):
        trimesh.creation.icosphere(2, radius=0.3 + 0.01 * k).export(style / "scans" / f"{k:05d}.obj")
    rng = np.random.default_rng(1)
    np.savez(
        style / "smpl_registrations.npz",
        betas=rng.normal(0, 0.5, 10),
        thetas=rng.normal(0, 0.1, (n, 72)),
        trans=rng.normal(0, 0.1, (n, 3)),
        frames=np.array([f"{k:05d}" for k in range(n)]),
    )
    return style


def test_clothseq_converter(tmp_path: Path) -> None:
    style = _clothseq_example(tmp_path)
    subject = convert_clothseq(style, tmp_path / "subject")
    assert subject.frames() == ("00000", "00001", "00002", "00003")
    assert subject.frames("test") == ("00003",) and len(subject.frames("train")) == 3
    assert np.isclose(subject.read_scan("00002").bounding_sphere.primitive.radius, 0.32, atol=0.01)
    assert subject.read_body().name == "mannequin-wooden"
    (style / "scans" / "00002.obj").unlink()
    with pytest.raises(DataError, match="00002"):
        convert_clothseq(style, tmp_path / "subject2")


@pytest.mark.slow
def test_render_cli_writes_a_png(tiny_subject: Path, tmp_path: Path) -> None:
    out = tmp_path / "frames.png"
    frames = SubjectDir(tiny_subject).frames()[:2]
    r = _cli("render", "--subject", str(tiny_subject), "--frames", *frames, "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = _cli("render", "--out", str(out))
    assert r.returncode == 2 and "nothing to render" in r.stderr
