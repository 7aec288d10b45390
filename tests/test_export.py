"""ONNX export: parity with torch, dynamic N, standard ops only, metadata, Triton config, bad input."""

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch
from scipy.spatial import cKDTree
from serve.serve_helpers import (
    Reply,
    ServerProcess,
    animate,
    call,
    decode_glb,
    flip_weight_bytes,
    readiness,
    validate_glb,
    without_metadata,
)
from smoke_run import smoke_config

from ngif_export.metadata import file_sha256
from ngif_export.parity import ParityError, check_parity, parity_poses, session
from ngif_export.triton import graph_signature, parse_config
from ngif_serve.engine.integrity import DIGEST_KEY, REFERENCE_KEY, graph_digest
from ngif_train.evaluation.reconstruct import reconstruct
from ngif_train.model.checkpoint import load_checkpoint, save_checkpoint
from ngif_train.model.config import ModelConfig, from_dict
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.training.trainer import open_run

pytestmark = pytest.mark.slow  # a model trained for real, then exported and served


@pytest.fixture(scope="module")
def trained(tiny_subject: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny model trained for real on the tiny subject: its checkpoint path."""
    run = tmp_path_factory.mktemp("export_run")
    return open_run(smoke_config(), tiny_subject, run, resume=False).run(progress=False)


def read_metadata(path: Path) -> dict[str, str]:
    """The metadata_props of an .onnx file."""
    return {p.key: p.value for p in onnx.load(str(path), load_external_data=False).metadata_props}


def _export(ckpt: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("ngif-export")
    return subprocess.run(
        [str(exe), str(ckpt), str(out), *extra], capture_output=True, text=True, timeout=600
    )


@pytest.fixture(scope="module")
def exported(trained: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    out = tmp_path_factory.mktemp("onnx") / "model.onnx"
    triton = out.parent / "triton"
    r = _export(trained, out, "--triton", str(triton))
    assert r.returncode == 0, r.stderr
    return out, triton, r.stdout


def test_cli_reports_what_it_wrote(exported) -> None:
    out, _, stdout = exported
    assert f"wrote {out}" in stdout and "outputs: sdf, normals, joints" in stdout
    assert "parity vs torch on 6 poses × 10000 points" in stdout


def test_parity_with_torch_on_many_points_and_poses(exported, trained: Path) -> None:
    report = check_parity(exported[0], load_checkpoint(trained), points_per_pose=10_000, seed=1)
    assert report.points_per_pose >= 10_000
    assert sum(share < 0.1 for share in report.ill_conditioned.values()) >= 5  # ≥ 5 poses compared in full
    assert report.normals_compared >= 3000  # the normals of ≥ 5 % of the points, those near the surface


def test_parity_check_catches_a_graph_that_disagrees(exported, trained: Path) -> None:
    """The check `ngif-export` relies on: a torch model 1 mm off the graph's SDF fails it."""
    checkpoint = load_checkpoint(trained)
    with torch.no_grad():
        checkpoint.model.sdf_net.mlp.out.bias += 1e-3
    with pytest.raises(ParityError, match="graph disagrees with the torch model"):
        check_parity(exported[0], checkpoint, points_per_pose=1000)


def test_parity_check_catches_normals_that_disagree_near_the_surface(exported, trained: Path) -> None:
    """A torch model whose canonical normals are tilted (about 3° before mapping) fails the check."""
    checkpoint = load_checkpoint(trained)
    with torch.no_grad():
        checkpoint.model.normal_net.mlp.out.bias += torch.tensor([0.05, 0.0, 0.0])
    with pytest.raises(ParityError, match="max normal angle"):
        check_parity(exported[0], checkpoint, points_per_pose=1000)


@pytest.mark.parametrize("n", [1, 7, 100_000])
def test_dynamic_point_count(exported, trained: Path, n: int) -> None:
    model = load_checkpoint(trained).model.float().eval()
    rng = np.random.default_rng(n)
    feeds = {
        "points": rng.uniform(-1, 1, (n, 3)).astype(np.float32),
        "pose": (parity_poses()["moderate"]).astype(np.float32),
        "betas": np.zeros(10, np.float32),
        "transl": np.array([0.1, 0.0, -0.2], np.float32),
    }
    sdf, normals, joints = session(exported[0]).run(None, feeds)
    assert sdf.shape == (n,) and normals.shape == (n, 3) and joints.shape == (24, 3)
    with torch.no_grad():
        ref_sdf, _ = model.sdf_and_normals(*(torch.as_tensor(v) for v in feeds.values()))
    good = np.abs(ref_sdf.numpy()) < 10  # finite everywhere; compare where un-posing is tame
    assert np.isfinite(sdf).all() and np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    assert np.abs(sdf - ref_sdf.numpy())[good].max() <= 1e-4


def test_graph_is_standard_onnx_only(exported) -> None:
    model = onnx.load(str(exported[0]))
    onnx.checker.check_model(model, full_check=True)
    assert {node.domain for node in model.graph.node} <= {"", "ai.onnx"}
    assert [o.domain for o in model.opset_import] in ([""], ["ai.onnx"])
    assert {"Inverse", "Det"}.isdisjoint(node.op_type for node in model.graph.node)
    assert [i.name for i in model.graph.input] == ["points", "pose", "betas", "transl"]


def test_each_network_layer_is_one_gemm(exported, trained: Path) -> None:
    """Every Linear of the networks traces to one Gemm that holds its bias (onnxruntime fuses it with
    the activation), not to a batched MatMul and a separate Add."""
    model = onnx.load(str(exported[0]))
    layers = sum(isinstance(m, torch.nn.Linear) for m in load_checkpoint(trained).model.modules())
    assert sum(n.op_type == "Gemm" for n in model.graph.node) == layers > 0


def test_metadata_round_trips(exported, trained: Path) -> None:
    meta = read_metadata(exported[0])
    ck = load_checkpoint(trained)
    assert meta["ngif.format"] == "1" and meta["ngif.checkpoint_sha256"] == file_sha256(trained)
    assert json.loads(meta["ngif.config"]) == json.loads(json.dumps(ck.config))
    assert "ngif.canonical_bounds" not in meta
    assert float(meta["ngif.bounds_margin"]) == ck.info.bounds_margin
    assert len(json.loads(meta["ngif.joint_names"])) == 24
    assert json.loads(meta["ngif.outputs"]) == ["sdf", "normals", "joints"]
    assert "negative inside" in json.loads(meta["ngif.conventions"])["sdf"]
    assert meta[DIGEST_KEY] == graph_digest(onnx.load(str(exported[0])))
    reference = json.loads(meta[REFERENCE_KEY])
    assert len(reference["points"]) == len(reference["sdf"]) == len(reference["normals"]) == 27
    assert reference["betas"] == pytest.approx(list(ck.info.betas))
    assert json.loads(meta["ngif.betas_range"]) == [[b, b] for b in ck.info.betas]  # one subject's


@pytest.mark.parametrize("strip", [(), (DIGEST_KEY,)])
def test_server_verifies_the_exported_weights(exported, tmp_path: Path, strip: tuple[str, ...]) -> None:
    """Untouched: ready. Bytes flipped inside a weight: live, not ready, the reason says which check
    failed (the digest; with the digest stripped too, the reference outputs)."""
    flipped, bad = tmp_path / "flipped.onnx", tmp_path / "bad.onnx"
    flip_weight_bytes(exported[0], flipped)
    without_metadata(flipped, bad, *strip)
    for model, status in ((exported[0], 200), (bad, 503)):
        server = ServerProcess(tmp_path, "--model", str(model), "--threads", "1", wait_ready=False)
        try:
            reply = readiness(server)
        finally:
            server.stop()
        assert reply.status == status, reply.body
    reason = reply.json()["reason"]
    assert ("outputs at the reference inputs differ" if strip else DIGEST_KEY) in reason, reason


def test_triton_repository_matches_the_graph(exported) -> None:
    out, triton, _ = exported
    config = parse_config((triton / "ngif" / "config.pbtxt").read_text())
    assert config.name == "ngif" and config.platform == "onnxruntime_onnx"
    assert (triton / "ngif" / "1" / "model.onnx").read_bytes() == out.read_bytes()
    signature = graph_signature(out)
    from tritonclient.grpc import model_config_pb2 as pb

    for kind, entries in (("input", config.input), ("output", config.output)):
        got = [(e.name, pb.DataType.Name(e.data_type), list(e.dims)) for e in entries]
        assert got == signature[kind]
    assert [e.name for e in config.output] == ["sdf", "normals", "joints"]
    assert list(config.input[0].dims) == [-1, 3]


@pytest.fixture(scope="module")
def sdf_only(trained: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny model exported with ``--sdf-only``."""
    out = tmp_path_factory.mktemp("sdf_only") / "sdf.onnx"
    r = _export(trained, out, "--sdf-only", "--parity-points", "2000")
    assert r.returncode == 0, r.stderr
    return out


def test_sdf_only_graph_matches_the_full_one(exported, sdf_only: Path) -> None:
    sdf_sess, full = session(sdf_only), session(exported[0])
    assert [o.name for o in sdf_sess.get_outputs()] == ["sdf", "joints"]
    feeds = {
        "points": np.random.default_rng(0).uniform(-1, 1, (500, 3)).astype(np.float32),
        "pose": parity_poses()["wide"].astype(np.float32),
        "betas": np.zeros(10, np.float32),
        "transl": np.zeros(3, np.float32),
    }
    assert np.allclose(sdf_sess.run(["sdf"], feeds)[0], full.run(["sdf"], feeds)[0], atol=1e-6)


def _serve_once(model: Path, tmp_path: Path, pose: list[float], **fields: object) -> tuple[dict, Reply]:
    """Start the real server on ``model``, get its model info and one ``/animate`` reply, stop it."""
    server = ServerProcess(tmp_path, "--model", str(model), "--threads", "1")
    try:
        info = call(server.port, "GET", "/v2/models/ngif").json()
        return info, animate(server.port, pose, **fields)
    finally:
        server.stop()


def test_export_then_serve_round_trip(exported, trained: Path, tmp_path: Path) -> None:
    """ngif-export's file in the real server: the GLB decodes to the mesh that the torch checkpoint
    gives through the same mesher (ngif-eval's reconstruct), with f_norm's normals."""
    pose = parity_poses()["moderate"]
    info, reply = _serve_once(exported[0], tmp_path, pose.tolist(), resolution=64, normals="network")
    assert reply.status == 200, reply.body[:300]
    assert info["parameters"]["normals"] == "network" and reply.headers["x-ngif-normals"] == "network"
    served = decode_glb(reply.body)
    checkpoint = load_checkpoint(trained)
    ours = reconstruct(
        checkpoint.model, checkpoint.info, pose, np.asarray(checkpoint.info.betas), np.zeros(3), 64
    )
    faces = len(served.faces)  # by count and place: see tests/test_eval_serve_mesh.py
    assert faces > 100 and abs(len(ours.mesh.faces) - faces) <= 1e-3 * faces
    to_ours, index = cKDTree(ours.mesh.vertices).query(served.vertices)
    assert to_ours.max() < 1e-4 and cKDTree(served.vertices).query(ours.mesh.vertices)[0].max() < 1e-4
    cosine = (served.vertex_normals * ours.mesh.vertex_normals[index]).sum(axis=1)
    assert np.median(cosine) > 1 - 1e-5


def _assert_same_export(fresh: Path, bundled: Path) -> None:
    """The same graph bytes and metadata, but the reference outputs onnxruntime recorded at export:
    its kernels round differently on another CPU (AVX2 against AVX-512: 4e-8 m of SDF)."""
    graphs, metadata = [], []
    for path in (fresh, bundled):
        model = onnx.load(str(path))
        metadata.append({p.key: p.value for p in model.metadata_props})
        del model.metadata_props[:]
        graphs.append(model.SerializeToString())
    assert graphs[0] == graphs[1], f"the bundled {bundled.name} is not this checkpoint's export"
    references = [json.loads(m.pop(REFERENCE_KEY)) for m in metadata]
    assert metadata[0] == metadata[1]
    assert references[0].keys() == references[1].keys()
    for key, value in references[0].items():
        recorded = np.asarray(references[1][key], dtype=np.float64)
        assert np.allclose(np.asarray(value, dtype=np.float64), recorded, rtol=0, atol=1e-6), key


def test_the_committed_checkpoint_exports_and_serves_the_bundled_mesh(tmp_path: Path) -> None:
    """A fresh ngif-export of the committed tight checkpoint, in the real server, gives the same GLB
    mesh as the bundled graph does (and the same graph)."""
    repo = Path(__file__).resolve().parents[1]
    fresh = tmp_path / "tight.onnx"
    r = _export(repo / "models" / "tight" / "model.pt", fresh, "--parity-points", "2000")
    assert r.returncode == 0, r.stderr
    bundled = repo / "ngif_serve" / "models" / "tight.onnx"
    _assert_same_export(fresh, bundled)
    pose = parity_poses()["moderate"].tolist()
    meshes = []
    for model in (fresh, bundled):
        _, reply = _serve_once(model, tmp_path, pose, resolution=96)
        assert reply.status == 200, reply.body[:300]
        meshes.append(decode_glb(reply.body))
    assert len(meshes[0].faces) > 1000
    assert np.array_equal(meshes[0].faces, meshes[1].faces)
    assert np.array_equal(meshes[0].vertices, meshes[1].vertices)


def test_the_server_serves_an_sdf_only_graph_with_mesh_normals(sdf_only: Path, tmp_path: Path) -> None:
    """The real server on the ``--sdf-only`` export: ready; its model info lists no normals output and
    says mesh normals; a request for network normals gets a valid GLB whose normals are the mesh's."""
    info, reply = _serve_once(sdf_only, tmp_path, [0.0] * 72, resolution=64, normals="network")
    assert [t["name"] for t in info["outputs"]] == ["sdf", "joints"]
    assert info["parameters"]["normals"] == "mesh"
    assert reply.status == 200, reply.body[:300]
    assert reply.headers["x-ngif-normals"] == "mesh" and reply.headers["x-ngif-queries-normals"] == "0"
    (tmp_path / "sdf_only.glb").write_bytes(reply.body)
    report = validate_glb(tmp_path / "sdf_only.glb")
    assert report["errors"] == 0, report["messages"]
    mesh = decode_glb(reply.body)
    assert len(mesh.faces) > 100
    area_weighted = np.zeros((len(mesh.vertices), 3))
    for corner in mesh.faces.T:
        np.add.at(area_weighted, corner, mesh.face_normals * mesh.area_faces[:, None])
    area_weighted /= np.linalg.norm(area_weighted, axis=1, keepdims=True)
    assert np.percentile((mesh.vertex_normals * area_weighted).sum(axis=1), 1) > 0.9999


@pytest.mark.parametrize("kind", ["missing", "truncated", "foreign", "wrong suffix"])
def test_bad_checkpoints_fail_cleanly(trained: Path, tmp_path: Path, kind: str) -> None:
    ckpt = tmp_path / "ck.pt"
    out = tmp_path / "out.onnx"
    if kind == "truncated":
        ckpt.write_bytes(trained.read_bytes()[:5000])
    elif kind == "foreign":
        torch.save({"state_dict": {}}, ckpt)
    elif kind == "wrong suffix":
        ckpt, out = trained, tmp_path / "out.txt"
    r = _export(ckpt, out)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ngif-export: error:"), r.stderr
    assert list(tmp_path.iterdir()) == ([ckpt] if ckpt.exists() and ckpt.parent == tmp_path else [])


def test_a_later_run_removes_stale_temporaries_of_its_output(trained: Path, tmp_path: Path) -> None:
    """A run killed before its rename leaves `.model.XXXXXXXX.tmp.onnx`; the next run to `model.onnx`
    removes it, and leaves other files' temporaries alone."""
    out = tmp_path / "model.onnx"
    fd, name = tempfile.mkstemp(prefix=".model.", suffix=".tmp.onnx", dir=tmp_path)  # as atomic_path
    os.close(fd)
    stale = [Path(name), tmp_path / ".model.k3j_9x0a.tmp.onnx"]
    others = [
        tmp_path / ".model.v2.abcdefgh.tmp.onnx",  # a temporary of model.v2.onnx
        tmp_path / ".other.abcdefgh.tmp.onnx",
        tmp_path / ".model.abcdefgh.tmp.ply",
        tmp_path / "notes.txt",
    ]
    for path in stale + others:
        path.write_bytes(b"partial")
    r = _export(trained, out, "--sdf-only", "--parity-points", "200")
    assert r.returncode == 0, r.stderr
    assert sorted(tmp_path.iterdir()) == sorted([out, *others])


@pytest.mark.parametrize("when", ["tracing", "writing or checking"])
def test_kill_9_mid_export_leaves_the_previous_output_whole(
    exported, trained: Path, tmp_path: Path, when: str
) -> None:
    """kill -9 while the temporary is still empty (tracing) or once it has bytes: `model.onnx` keeps
    the previous export's bytes and nothing else takes a final name. The next run removes the
    temporary left behind (test_a_later_run_removes_stale_temporaries_of_its_output)."""
    out = tmp_path / "model.onnx"
    previous = exported[0].read_bytes()
    out.write_bytes(previous)
    exe = Path(sys.executable).with_name("ngif-export")
    proc = subprocess.Popen([str(exe), str(trained), str(out)], stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while proc.poll() is None and time.monotonic() < deadline:
        temporaries = list(tmp_path.glob(".model.*.tmp.onnx"))
        if temporaries and (when == "tracing" or temporaries[0].stat().st_size > 0):
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    assert proc.wait(30) == -signal.SIGKILL, "the export finished before it could be killed"
    assert out.read_bytes() == previous
    assert [p.name for p in tmp_path.iterdir() if not p.name.startswith(".")] == ["model.onnx"]
    (left,) = tmp_path.glob(".model.*.tmp.onnx")
    assert when == "tracing" or left.stat().st_size > 0


def test_a_model_without_a_normal_network_exports_sdf_only(trained: Path, tmp_path: Path) -> None:
    """Ablation (b) has no f_norm: `ngif-export` writes its SDF-only graph instead of failing."""
    ckpt = load_checkpoint(trained)
    config = dict(ckpt.config, model=dict(ckpt.config["model"], normals=None))
    model = NeuralGIF(from_dict(ModelConfig, config["model"]), ckpt.model.skeleton.data())
    weights = {k: v for k, v in ckpt.model.state_dict().items() if not k.startswith("normal_net.")}
    model.load_state_dict(weights)
    no_normals = tmp_path / "b.pt"
    save_checkpoint(no_normals, model.eval(), config, ckpt.info)
    r = _export(no_normals, tmp_path / "b.onnx")
    assert r.returncode == 0, r.stderr
    assert "exporting SDF only" in r.stdout
    assert [o.name for o in session(tmp_path / "b.onnx").get_outputs()] == ["sdf", "joints"]
