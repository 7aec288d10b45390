"""FLOPs per query point of a Neural-GIF (2 per multiply-add, matrix products only).

A grid SDF query runs f_w, the transform blend, f_def (+ f_def-β) and f_CSDF on every point; the
normal net runs only on the final mesh vertices. Elementwise work (encodings, activations,
distances, the 3×3 inverse) is left out: it adds a few percent.
"""

from dataclasses import dataclass

from ngif_train.body.smpl_tree import NUM_BETAS, NUM_JOINTS
from ngif_train.model.config import ModelConfig, NetConfig
from ngif_train.model.mlp import mlp_flops
from ngif_train.model.neural_gif import POSE_COND_DIM, conditioning_dim
from ngif_train.model.part_skinning import part_skinning_flops

_BLEND = 2 * NUM_JOINTS * 16  # Σ wᵢBᵢ over 4×4 transforms
_TRANSFORM = 2 * 9 + 2 * 9  # root-frame rotation of p and the un-posing 3×3 product
_JOINT_FRAMES = 2 * 9 * NUM_JOINTS  # the point rotated into each joint frame (skinning_parts)
_POSE = 2 * (NUM_JOINTS - 1) * POSE_COND_DIM  # w∘θ as one product with the block matrix of θ
_CHAIN = 2 * NUM_JOINTS * NUM_JOINTS  # weights summed down the kinematic chain (pose_chain)
_PAIR = 2 * 5  # a squared distance as [p, ‖p‖², 1]·[−2q, 1, ‖q‖²] (features.squared_distances)
_DISTANCES = _PAIR * NUM_JOINTS  # distances to the 24 joints (f_w's feature, f_def's and f_CSDF's)
_PRIOR = (2 * 3 + _PAIR) * NUM_JOINTS  # the capsule prior: (p − a)·d and ‖p − a‖² for the 24 capsules
_CYCLE = _PRIOR + _BLEND + 2 * 9  # cycle distance: the capsule prior at p̄, its transform blend, re-posing p̄
_SHAPE_MAP = _BLEND + 2 * 9  # the shape map: blending the 24 Sᵢ(β), applying the inverse (shape_map)


def _anchor_prior(anchors: int) -> int:
    """The anchor prior: ‖p − a‖² to every posed anchor, then the kernel times their weights."""
    return _PAIR * anchors + 2 * anchors * NUM_JOINTS


def _body_fill(anchors: int) -> int:
    """The body fill: ‖p − a‖² to every posed anchor, then the nearest one's height and reach."""
    return _PAIR * anchors + 2 * 2 * 3


@dataclass(frozen=True)
class FlopCount:
    """Per-point FLOPs of each part of a query."""

    skinning: int
    geometry: int  # blending and applying transforms, the weighted pose, the cycle distance, the body fill
    displacement: int
    sdf: int
    normals: int

    @property
    def sdf_path(self) -> int:
        """What a grid SDF query costs per point."""
        return self.skinning + self.geometry + self.displacement + self.sdf


def _net(net: NetConfig | None, cond_dim: int, out_dim: int) -> int:
    if net is None:
        return 0
    return mlp_flops(3 + 6 * net.octaves + cond_dim, net.width, net.depth, out_dim)


def _skinning(config: ModelConfig) -> int:
    if config.skinning is not None and config.skinning_parts:
        net = part_skinning_flops(config.skinning)
    else:
        net = _net(config.skinning, NUM_JOINTS + _shape_inputs(config), NUM_JOINTS)
    if not _has_prior(config):
        return net
    assert config.skinning_prior is not None
    anchors = config.skinning_prior.anchors
    return net + (_anchor_prior(anchors) if anchors else _PRIOR)


def _shape_inputs(config: ModelConfig) -> int:
    """β's inputs to each network of a multi-shape model."""
    return NUM_BETAS if config.betas_input else 0


def _has_prior(config: ModelConfig) -> bool:
    return config.skinning is not None and config.skinning_prior is not None


def count_flops(config: ModelConfig) -> FlopCount:
    """FLOPs per point of each network of `config` as a grid query runs it."""
    cond = conditioning_dim(config)
    frames = config.skinning is not None and config.skinning_parts
    prior = _has_prior(config)
    sdf_cond = cond + int(prior and config.cycle_feature)
    return FlopCount(
        skinning=_skinning(config),
        geometry=_BLEND
        + _TRANSFORM
        + _POSE
        + (_CHAIN if config.pose_chain else 0)
        + (_CYCLE if prior and (config.cycle_gate is not None or config.cycle_feature) else 0)
        + (_JOINT_FRAMES if frames else 0)
        + (_SHAPE_MAP if config.shape_map else 0)
        + (_body_fill(config.body_fill.anchors) if config.body_fill else 0)
        + _DISTANCES
        * (1 + int(config.skinning is not None and not frames) + int(config.displacement is not None)),
        displacement=_net(config.displacement, cond, 3) + _net(config.shape_displacement, NUM_BETAS, 3),
        sdf=_net(config.sdf, sdf_cond, 1),
        normals=_net(config.normals, sdf_cond, 3),
    )
