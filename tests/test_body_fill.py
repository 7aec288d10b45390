"""The body fill: points well inside the posed body are inside, points outside it are left alone."""

import numpy as np
import pytest
import torch

from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.parts import body_parts
from ngif_train.body.skeleton import Skeleton
from ngif_train.data.sdf import signed_distance
from ngif_train.model.body_fill import BodyFill
from ngif_train.model.config import BodyFillConfig, ConfigError, ModelConfig, NetConfig
from ngif_train.model.neural_gif import NeuralGIF
from ngif_train.synth.motions import motion_frames, preset_pose
from ngif_train.synth.subject import scan_frame


@pytest.fixture(scope="module")
def body():
    return load_mannequin()


@pytest.fixture(scope="module")
def fill(body) -> BodyFill:
    module = BodyFill(BodyFillConfig())
    module.set_body(body.vertices, body.faces, body.weights)
    return module


def _posed(body, pose: np.ndarray, transl: np.ndarray):
    """Transforms (1, 24, 4, 4) of a pose and 60 000 points around its bare body, with their true
    signed distance to it (bare scan: no garment, no coat)."""
    _, transforms = Skeleton(body.skeleton)(
        torch.tensor(pose[None], dtype=torch.float32),
        torch.tensor(body.betas[None], dtype=torch.float32),
        torch.tensor(transl[None]).float(),
    )
    scan = scan_frame(body, body_parts(body.faces), pose, transl, "none", seed=0, coat=0.0)
    rng = np.random.default_rng(0)
    surface = scan.sample(20_000)
    points = np.concatenate(
        [
            surface + rng.normal(0, 0.03, surface.shape),
            rng.uniform(scan.bounds[0] - 0.1, scan.bounds[1] + 0.1, (40_000, 3)),
        ]
    )
    return transforms, points, signed_distance(points, scan)[0]


@pytest.mark.parametrize("pose_name", ["Sit", "kick"])
def test_the_fill_holds_the_inside_of_the_posed_body_and_nothing_outside(body, fill, pose_name) -> None:
    if pose_name == "kick":  # out of distribution: the leg raised high
        poses, trans = motion_frames("kick", body.skeleton)
        pose, transl = poses[6], trans[6]
    else:
        pose, transl = preset_pose(pose_name), np.array([0.3, 0.0, -0.2])
    transforms, points, truth = _posed(body, pose, transl)
    with torch.no_grad():
        f = fill(torch.tensor(points[None], dtype=torch.float32), transforms)[0].numpy()
    deep, outside = truth < -0.03, truth > 0
    assert deep.sum() > 1000 and (f[deep] < 0).mean() > 0.5  # most of the deep interior is filled
    assert (f[truth > 0.005] >= 0).all()  # nothing 5 mm or more outside the body (measured: none at all)
    assert (f[outside] < 0).mean() < 1e-4


def test_the_fill_bounds_the_sdf_from_above_at_query_time_only(body) -> None:
    tiny = NetConfig(width=16, depth=2, octaves=1)
    model = NeuralGIF(
        ModelConfig(skinning=tiny, displacement=None, sdf=tiny, normals=None, body_fill=BodyFillConfig()),
        body.skeleton,
    )
    with pytest.raises(ValueError, match="faces"):
        model.set_body(body.vertices, body.weights)
    model.set_bodies([body])
    model.sdf_net.mlp.zero_output()  # the network says "on the surface" everywhere
    pose = torch.tensor(preset_pose("Sit")[None], dtype=torch.float32)
    noise = torch.rand(1, 2000, 3, generator=torch.Generator().manual_seed(0))
    points = noise * torch.tensor([1.0, 1.8, 1.0]) - torch.tensor([0.5, 1.2, 0.5])
    zeros = torch.zeros(1, 10), torch.zeros(1, 3)
    with torch.no_grad():
        bounded = model.query(points, pose, *zeros).sdf
        raw = model.query(points, pose, *zeros, gate=False).sdf
        assert model.body_fill is not None
        f = model.body_fill(points, model.skeleton(pose, *zeros)[1])
    assert torch.equal(bounded, torch.minimum(raw, f))
    assert (bounded < 0).sum() > 20  # it fills the body's inside (the pelvis, the thighs)


def test_a_multi_shape_fill_follows_the_body_shape(fill) -> None:
    """Fitted over three training bodies (β1 = −2, 0, 2), the fill holds the inside of an unseen
    smaller body (β1 = −1.5) and nothing outside it, where the mean body's own fill spills out."""
    bodies = [load_mannequin(np.array([b] + [0.0] * 9)) for b in (-2.0, 0.0, 2.0)]
    multi = BodyFill(BodyFillConfig(), shapes=True)
    multi.set_shapes(bodies)
    unseen = load_mannequin(np.array([-1.5] + [0.0] * 9))
    transforms, points, truth = _posed(unseen, preset_pose("Walk"), np.zeros(3))
    betas = torch.tensor(unseen.betas[None], dtype=torch.float32)
    with torch.no_grad():
        f = multi(torch.tensor(points[None], dtype=torch.float32), transforms, betas)[0].numpy()
        mean_only = fill(torch.tensor(points[None], dtype=torch.float32), transforms)[0].numpy()
    deep, outside = truth < -0.03, truth > 0.005
    assert deep.sum() > 1000 and (f[deep] < 0).mean() > 0.5
    assert (f[outside] < 0).sum() == 0
    assert (mean_only[outside] < 0).sum() > 40  # the mean body is larger: its fill spills (measured 81)


def test_pose_burial_drops_the_anchors_a_pose_pushes_into_another_part(body, fill) -> None:
    """Sitting pushes the thighs' upper ends into the pelvis: with `pose_burial` their anchors are
    dropped, so more of the deep inside is filled, and still nothing outside."""
    burial = BodyFill(BodyFillConfig(pose_burial=True))
    burial.set_body(body.vertices, body.faces, body.weights)
    transforms, points, truth = _posed(body, preset_pose("Sit"), np.zeros(3))
    rest = torch.eye(4).expand(1, 24, 4, 4)
    with torch.no_grad():
        p = torch.tensor(points[None], dtype=torch.float32)
        before, after = fill(p, transforms)[0].numpy(), burial(p, transforms)[0].numpy()
        dropped = [int((burial.posed(t)[0].abs() > 100).any(-1).sum()) for t in (rest, transforms)]
    deep = truth < -0.03
    assert (after[deep] < 0).mean() > (before[deep] < 0).mean() + 0.03, (before, after)  # 0.58 → 0.63
    assert (after[truth > 0.005] >= 0).all()
    assert dropped[1] > 2 * dropped[0], dropped  # measured 41 at rest (where parts meet), 145 sitting


def test_body_fill_config_is_checked() -> None:
    with pytest.raises(ConfigError, match="body fill"):
        BodyFillConfig(margin=0.0)
