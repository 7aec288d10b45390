"""The SDF-only and joints-only graphs cut from the one .onnx file, and the split of a graph into
the work of a pose and the work of each chunk of points."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from fake_model import build_fake_model, write_fake_model
from serve_helpers import without_metadata

from ngif_serve.engine.graph_cut import prune_to_outputs, split_per_point
from ngif_serve.engine.model_file import ModelError, read_model

FEED = {
    "pose": np.full(72, 0.1, np.float32),
    "betas": np.zeros(10, np.float32),
    "transl": np.zeros(3, np.float32),
}


def session(model: onnx.ModelProto) -> ort.InferenceSession:
    return ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])


def tanh_layers(model: onnx.ModelProto) -> int:
    return sum(n.op_type == "Tanh" for n in model.graph.node)


def test_sdf_and_normal_graphs_drop_each_others_network() -> None:
    full = build_fake_model(mlp_width=16, mlp_layers=3, normal_mlp_layers=5)
    sdf_only = prune_to_outputs(full, ["sdf"])
    onnx.checker.check_model(sdf_only)
    normals_only = prune_to_outputs(full, ["normals"])
    # 3 SDF-branch layers and 5 normal-branch layers: each cut keeps only its own
    assert (tanh_layers(full), tanh_layers(sdf_only), tanh_layers(normals_only)) == (8, 3, 5)
    assert [o.name for o in sdf_only.graph.output] == ["sdf"]
    points = np.random.default_rng(0).uniform(-1, 2, (500, 3)).astype(np.float32)
    want = session(full).run(["sdf"], {"points": points, **FEED})[0]
    got = session(sdf_only).run(["sdf"], {"points": points, **FEED})[0]
    np.testing.assert_array_equal(got, want)


def test_joints_graph_needs_no_points() -> None:
    joints_only = prune_to_outputs(build_fake_model(), ["joints"])
    assert {i.name for i in joints_only.graph.input} == {"pose", "betas", "transl"}
    assert session(joints_only).run(["joints"], FEED)[0].shape == (24, 3)


BUNDLED = Path(__file__).parents[2] / "ngif_serve" / "models"


def reads(node: onnx.NodeProto) -> set[str]:
    return {name for name in node.input if name}


@pytest.mark.parametrize("source", ["fake", "tight", "default"])
@pytest.mark.parametrize("output", ["sdf", "normals"])
def test_the_pose_and_point_stages_give_the_whole_graphs_outputs(source: str, output: str) -> None:
    full = build_fake_model() if source == "fake" else onnx.load(str(BUNDLED / f"{source}.onnx"))
    whole = prune_to_outputs(full, [output])
    pose, point = split_per_point(whole)
    assert pose.graph.node and {i.name for i in pose.graph.input} <= set(FEED)
    # the pose stage never reads the points; each node of the point stage reads them (directly or
    # through another) or constants only: nothing that depends on the pose alone is left there
    assert all("points" not in reads(n) for n in pose.graph.node)
    per_point, constant = {"points"}, {t.name for t in point.graph.initializer}
    for node in point.graph.node:
        if reads(node) & per_point:
            per_point |= set(node.output)
        else:
            assert reads(node) <= constant, node.name
            constant |= set(node.output)
    pts = np.random.default_rng(0).uniform(-1, 1, (700, 3)).astype(np.float32)
    body = {**FEED, "transl": np.array([0.2, -0.1, 0.3], np.float32)}
    pose_run = session(pose)
    bound = dict(zip([o.name for o in pose.graph.output], pose_run.run(None, body), strict=True))
    feed = {**body, **bound, "points": pts}
    got = session(point).run([output], {i.name: feed[i.name] for i in point.graph.input})[0]
    want = session(whole).run([output], {i.name: feed[i.name] for i in whole.graph.input})[0]
    np.testing.assert_array_equal(got, want)


def test_unknown_output_is_an_error() -> None:
    with pytest.raises(ValueError, match="no output"):
        prune_to_outputs(build_fake_model(), ["occupancy"])


def test_contract_violations_are_reported(tmp_path: Path) -> None:
    model = build_fake_model()
    del model.metadata_props[:]
    onnx.save(model, str(tmp_path / "no_meta.onnx"))
    with pytest.raises(ModelError, match="metadata_props missing"):
        read_model(tmp_path / "no_meta.onnx")
    (tmp_path / "junk.onnx").write_bytes(b"\x08\x07not a protobuf at all" * 10)
    with pytest.raises(ModelError, match="not a valid ONNX model"):
        read_model(tmp_path / "junk.onnx")
    with pytest.raises(ModelError, match="cannot read model file"):
        read_model(tmp_path / "absent.onnx")


def test_default_betas_are_read_and_checked(tmp_path: Path) -> None:
    subject = (0.5,) * 10
    write_fake_model(tmp_path / "subject.onnx", default_betas=subject)
    assert read_model(tmp_path / "subject.onnx")[1].default_betas == list(subject)
    without_metadata(tmp_path / "subject.onnx", tmp_path / "old.onnx", "ngif.default_betas")
    assert read_model(tmp_path / "old.onnx")[1].default_betas == [0.0] * 10  # files from before the key
    model = onnx.load(str(tmp_path / "subject.onnx"))
    next(p for p in model.metadata_props if p.key == "ngif.default_betas").value = "[1, 2]"
    onnx.save(model, str(tmp_path / "short.onnx"))
    with pytest.raises(ModelError, match="default_betas"):
        read_model(tmp_path / "short.onnx")
