"""Multi-shape models (paper §3.4, `model.betas_input`): priors that follow β, the single-shape
path unchanged, and a tiny model trained for real on two body shapes, then exported."""

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch
import trimesh
from smoke_run import smoke_config

from ngif_export.onnx_export import export_graph
from ngif_export.parity import check_parity, session
from ngif_serve.engine.contract import BETAS_RANGE_KEY
from ngif_train.body.mannequin import load_mannequin
from ngif_train.data.layout import SubjectDir
from ngif_train.data.prepare import SampleCounts, prepare_subject
from ngif_train.data.sdf import signed_distance
from ngif_train.data.synthesize import synthesize_subject
from ngif_train.model.anchor_prior import AnchorPrior
from ngif_train.model.checkpoint import load_checkpoint
from ngif_train.model.config import ConfigError, ModelConfig, NetConfig, PriorConfig
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.model.shape_fit import fit_linear_in_betas
from ngif_train.training.config import RunConfig
from ngif_train.training.trainer import open_run

TINY = NetConfig(width=16, depth=2, octaves=1)


def _betas(b1: float) -> np.ndarray:
    return np.r_[b1, np.zeros(9)]


def test_linear_fit_is_exact_on_linear_data_and_one_shape_has_no_directions() -> None:
    rng = np.random.default_rng(0)
    base, dirs = rng.normal(size=(5, 3)), np.zeros((5, 3, 10))
    dirs[..., :3] = rng.normal(size=(5, 3, 3))  # only β1…β3 vary
    betas = np.zeros((4, 10))
    betas[:, :3] = rng.normal(size=(4, 3))
    got_base, got_dirs = fit_linear_in_betas(betas, base + np.einsum("vck,sk->svc", dirs, betas))
    assert np.allclose(got_base, base) and np.allclose(got_dirs, dirs)
    one_base, one_dirs = fit_linear_in_betas(betas[:1], np.ones((1, 5, 3)))
    assert np.array_equal(one_base, np.ones((5, 3))) and not one_dirs.any()


def test_multi_shape_anchors_follow_the_body_shape() -> None:
    bodies = [load_mannequin(_betas(b)) for b in (-2.0, 0.0, 2.0)]
    prior = AnchorPrior(PriorConfig(anchors=256), shapes=True)
    prior.set_shapes(
        np.stack([b.betas for b in bodies]),
        np.stack([b.vertices for b in bodies]),
        np.stack([b.weights for b in bodies]),
    )
    assert prior.anchor_dirs is not None
    unseen = load_mannequin(_betas(1.0))  # between the training shapes
    moved = (prior.anchors + prior.anchor_dirs @ torch.as_tensor(unseen.betas, dtype=torch.float32)).numpy()
    gap = np.linalg.norm(unseen.vertices[None] - moved[:, None], axis=-1).min(1)
    assert gap.max() < 3e-3  # the mannequin is linear in β to ≈ 2 mm
    fixed = np.linalg.norm(unseen.vertices[None] - prior.anchors.numpy()[:, None], axis=-1).min(1)
    assert fixed.max() > 0.03  # the β = 0 anchors alone miss the taller body by centimetres


def test_several_bodies_need_a_multi_shape_model() -> None:
    bodies = [load_mannequin(_betas(b)) for b in (-2.0, 2.0)]
    model = NeuralGIF(
        ModelConfig(skinning=TINY, displacement=TINY, sdf=TINY, normals=TINY), bodies[0].skeleton
    )
    with pytest.raises(ConfigError, match="betas_input"):
        model.set_bodies(bodies)


def test_the_shape_map_takes_an_unseen_body_to_the_mean_shape() -> None:
    """Its defining property, through the model: the posed vertices of a body between the training
    shapes, un-posed with their own weights, land on the mean training shape's rest vertices."""
    bodies = [load_mannequin(_betas(b)) for b in (-2.0, 0.0, 2.0)]
    unseen = load_mannequin(_betas(1.0))
    config = ModelConfig(skinning=TINY, displacement=None, sdf=TINY, normals=None, betas_input=True)
    pose = torch.tensor(np.random.default_rng(0).normal(0, 0.3, (1, 72)), dtype=torch.float32)
    posed, _ = unseen.pose(pose[0].numpy())
    points = torch.as_tensor(posed, dtype=torch.float32)
    weights = torch.as_tensor(unseen.weights, dtype=torch.float32)[None]
    betas = torch.as_tensor(unseen.betas, dtype=torch.float32)[None]
    gaps = {}
    for shape_map in (False, True):
        model = NeuralGIF(replace(config, shape_map=shape_map), bodies[0].skeleton)
        model.set_bodies(bodies)
        with torch.no_grad():
            q = model.query(points, pose, betas, torch.zeros(1, 3), weights=weights)
        gaps[shape_map] = np.linalg.norm(q.canonical[0].numpy() - bodies[1].vertices, axis=-1)
    assert gaps[True].mean() < 5e-4 and gaps[True].max() < 3e-3  # measured 0.21 / 1.8 mm
    assert gaps[False].mean() > 0.03  # its own rest pose: a taller body, centimetres off (37 mm)


def test_a_shape_map_needs_a_multi_shape_model() -> None:
    with pytest.raises(ConfigError, match="betas_input"):
        ModelConfig(shape_map=True)


@pytest.mark.parametrize(("anchors", "shape_map"), [(64, False), (0, False), (0, True)])
def test_a_one_shape_multi_shape_model_with_zero_beta_weights_is_the_single_shape_model(
    anchors: int, shape_map: bool
) -> None:
    """Same weights, β's input columns zero: the multi-shape path gives the single-shape SDF and
    normals at the subject's betas (β enters every network as its last inputs)."""
    body = load_mannequin(_betas(1.5))
    config = ModelConfig(
        skinning=TINY,
        displacement=TINY,
        sdf=TINY,
        normals=TINY,
        skinning_prior=PriorConfig(floor=0.005, spread=0.1, anchors=anchors),
    )
    single = NeuralGIF(config, body.skeleton)
    multi = NeuralGIF(replace(config, betas_input=True, shape_map=shape_map), body.skeleton)
    single.set_bodies([body])
    multi.set_bodies([body])
    torch.manual_seed(0)
    with torch.no_grad():
        for p in single.parameters():
            p.normal_(0, 0.3)  # every network's output non-zero
        state = single.state_dict()
        for name, value in multi.state_dict().items():
            if name in state and state[name].shape == value.shape:
                value.copy_(state[name])
            elif name.endswith("mlp.inp.weight"):
                value.zero_()[:, : state[name].shape[1]] = state[name]
            else:
                assert name.endswith(("anchor_dirs", "shape_dirs", "mean_betas")), name
    pose = torch.randn(1, 72) * 0.3
    betas = torch.as_tensor(body.betas, dtype=torch.float32)[None]
    transl = torch.tensor([[0.1, -0.2, 0.3]])
    joints, _ = single.skeleton(pose, betas, transl)
    points = joints[:, :1] + torch.randn(1, 2000, 3) * 0.4
    with torch.no_grad():
        a = single.query(points, pose, betas, transl, normals=True)
        b = multi.query(points, pose, betas, transl, normals=True)
        other = multi.query(points, pose, betas + 1.0, transl)
    assert torch.allclose(a.sdf, b.sdf, atol=1e-5, rtol=0)
    assert torch.allclose(a.normals, b.normals, atol=1e-4, rtol=0)
    assert (other.sdf - b.sdf).abs().max() > 1e-3  # β does reach the networks


@pytest.fixture(scope="module")
def two_shapes(tmp_path_factory: pytest.TempPathFactory, tiny_counts: SampleCounts) -> list[Path]:
    """Two prepared unclothed subjects, β1 = −2 and +2: one training and one held-out motion × 2 frames."""
    roots = []
    for b1 in (-2.0, 2.0):
        root = tmp_path_factory.mktemp("shapes") / f"b1{b1:+g}"
        synthesize_subject(
            root,
            motions=("walk_00", "test_walk"),
            frames_per_motion=2,
            garment="none",
            betas=_betas(b1),
            workers=1,
            progress=False,
        )
        prepare_subject(root, counts=tiny_counts, workers=1, progress=False)
        roots.append(root)
    return roots


def _multi_shape_config() -> RunConfig:
    config = smoke_config(steps=(20, 600, 40, 10))  # 300 SDF steps left it at the margin
    stages = list(config.train.stages)
    stages[2] = replace(stages[2], train=(*stages[2].train, "shape_displacement"))
    tiny = NetConfig(width=32, depth=2, octaves=2)
    model = replace(config.model, betas_input=True, shape_map=True, shape_displacement=tiny)
    return replace(config, model=model, train=replace(config.train, stages=tuple(stages)))


@pytest.fixture(scope="module")
def trained(two_shapes: list[Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("multishape_run")
    return open_run(_multi_shape_config(), two_shapes, run, resume=False).run(progress=False)


@pytest.mark.slow
def test_a_two_shape_model_separates_the_shapes(two_shapes: list[Path], trained: Path) -> None:
    """Where one body is and the other is not, the SDF's sign follows the body of the query's β."""
    ckpt = load_checkpoint(trained)
    assert ckpt.info.betas_range[0] == (-2.0, 2.0) and ckpt.info.betas_range[1] == (0.0, 0.0)
    assert ckpt.info.betas == tuple(np.zeros(10))
    assert ckpt.info.provenance["train_frames"] == 4
    subjects = [SubjectDir(r) for r in two_shapes]
    frame = subjects[0].frames("train")[0]
    scans = [s.read_scan(frame) for s in subjects]
    rng = np.random.default_rng(0)
    points = np.concatenate([s.sample(4000, seed=1) for s in scans]) + rng.normal(0, 0.03, (8000, 3))
    truth = np.stack([signed_distance(points, s)[0] for s in scans])
    only = [(truth[i] < -0.01) & (truth[1 - i] > 0.01) for i in range(2)]  # inside i, outside the other
    assert min(m.sum() for m in only) > 100
    sdf = []
    for s in subjects:
        params = s.read_params()
        i = params.index(frame)
        args = [
            torch.as_tensor(a[i], dtype=torch.float32) for a in (params.poses, params.betas, params.trans)
        ]
        with torch.no_grad():
            sdf.append(ckpt.model.sdf(torch.as_tensor(points, dtype=torch.float32), *args).numpy())
    for i in range(2):
        assert ((sdf[i] < 0) == (truth[i] < 0)).mean() > 0.85  # a tiny model (measured 0.89–0.92)
        own, other = sdf[i][only[i]], sdf[1 - i][only[i]]
        assert (own < other).mean() > 0.9  # nearer the inside with the body's own β (0.97–1.0)
        assert ((own < 0) & (other > 0)).mean() > 0.6  # inside with its β, outside with the other's (0.81–)


@pytest.mark.slow
def test_a_multi_shape_checkpoint_exports_with_its_betas_range_and_parity(
    trained: Path, tmp_path: Path
) -> None:
    ckpt = load_checkpoint(trained)
    out = tmp_path / "shapes.onnx"
    reports = []
    export_graph(
        ckpt, trained, out, check=lambda p: reports.append(check_parity(p, ckpt, points_per_pose=2000))
    )
    meta = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert meta[BETAS_RANGE_KEY] == "[[-2.0, 2.0]" + ", [0.0, 0.0]" * 9 + "]"
    assert any("β high" in name for name in reports[0].ill_conditioned)
    # the graph's betas input changes the body: the two shapes' SDFs differ at the same points
    sess = session(out)
    feeds = {
        "points": np.random.default_rng(0).normal(0, 0.5, (500, 3)).astype(np.float32),
        "pose": np.zeros(72, np.float32),
        "transl": np.zeros(3, np.float32),
    }
    low, high = (sess.run(["sdf"], feeds | {"betas": _betas(b).astype(np.float32)})[0] for b in (-2.0, 2.0))
    assert np.abs(low - high).max() > 0.05


@pytest.mark.slow
def test_a_multi_shape_model_takes_a_body_fill_that_follows_beta(
    two_shapes: list[Path], trained: Path, tmp_path: Path
) -> None:
    """scripts/add_body_fill.py fits the fill (with pose burial, as bundled) over the training
    bodies; the export keeps parity and the graph fills the inside of each body at its own β."""
    filled = tmp_path / "filled.pt"
    script = Path(__file__).parents[1] / "scripts" / "add_body_fill.py"
    cmd = [
        sys.executable,
        str(script),
        str(trained),
        str(filled),
        "--data",
        *map(str, two_shapes),
        "--pose-burial",
    ]
    subprocess.run(cmd, check=True, capture_output=True)
    ckpt = load_checkpoint(filled)
    assert ckpt.model.body_fill is not None and ckpt.model.body_fill.anchor_dirs is not None
    out = tmp_path / "filled.onnx"
    export_graph(ckpt, filled, out, check=lambda p: check_parity(p, ckpt, points_per_pose=2000))
    sess = session(out)
    for root in two_shapes:
        body = SubjectDir(root).read_body()
        points = np.random.default_rng(0).uniform(body.vertices.min(0), body.vertices.max(0), (20_000, 3))
        truth = signed_distance(points, trimesh.Trimesh(body.vertices, body.faces, process=False))[0]
        deep = points[truth < -0.03].astype(np.float32)
        feeds = {"points": deep, "pose": np.zeros(72, np.float32), "transl": np.zeros(3, np.float32)}
        sdf = sess.run(["sdf"], feeds | {"betas": body.betas.astype(np.float32)})[0]
        betas = torch.tensor(body.betas[None], dtype=torch.float32)
        with torch.no_grad():
            transforms = ckpt.model.skeleton(torch.zeros(1, 72), betas, torch.zeros(1, 3))[1]
            bound = ckpt.model.body_fill(torch.from_numpy(deep)[None], transforms, betas)[0].numpy()
        assert len(deep) > 100 and (bound < 0).mean() > 0.5  # the fill holds most of the deep inside
        assert (sdf <= bound + 1e-4).all()  # and the graph is bounded by it
