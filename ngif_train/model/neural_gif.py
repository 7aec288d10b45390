"""The composed Neural-GIF: posed point → blend weights → canonical point → displacement → SDF, normal.

    w   = softmax(log(w_prior(p) + ε) + Δ),  Δ = b·tanh(f_w(R₀ᵀ(p − J₀), ‖p − Jⱼ‖/Σ‖p − Jⱼ‖) / b)
    p̄   = (Σ wᵢBᵢ)⁻¹ p                                   closed-form affine inverse
    p̄  ← (Σ wᵢSᵢ(β))⁻¹ p̄                                 with `shape_map`: to the mean shape's rest pose
    Δp̄  = f_def(p̄ − J̄₀, [w'∘θ, ‖p̄ − J̄ⱼ‖])  (+ f_def-β(p̄ − J̄₀, β) when enabled)
    c   = ‖LBS(p̄, w_prior(p̄)) − p‖                        the cycle distance
    d   = max(f_CSDF(q − J̄₀, [w'∘θ, ‖q − J̄ⱼ‖, c/s]), c − g),  q = p̄ + Δp̄
    d  ← min(d, f_body(p))                                with `body_fill`: the body's interior is inside
    n   = normalise((Σ wᵢBᵢ)₃ₓ₃⁻ᵀ f_norm(q − J̄₀, [w'∘θ, ‖q − J̄ⱼ‖, c/s]))

A multi-shape model (`betas_input`) appends β to the conditioning of f_w, f_def, f_CSDF and f_norm,
and its prior's anchors or capsules follow β (linear fits over the training bodies). With
`shape_map`, its canonical space is the mean training shape's rest pose (`ShapeMap`): J̄ⱼ are then
that shape's joints, and the cycle distance is taken in the body's own rest pose, before the map.
With `gravity_input`, w'∘θ is followed by gravity's direction in the root frame, R₀ᵀ(0, −1, 0),
wherever it conditions f_def, f_CSDF and f_norm: a dress hangs plumb when the pelvis tilts.
Bᵢ include the translation, Jⱼ are the posed joints and J̄ⱼ the canonical (rest) joints of β;
w_prior is the smooth body prior: the posed body's softly nearest anchor vertices (`anchor_prior`)
or its parts' capsules (`skinning_prior`); without one, w = softmax(f_w(…)), the paper's. The
cycle distance c always re-poses with the capsules' canonical weights (cheap, and smooth enough
there). It tells f_CSDF and f_norm (`cycle_feature`, as LEAP feeds it to its occupancy network)
which of the posed points that un-pose to one canonical place it is looking at: where bones bend,
blending folds free space onto the body, and only c tells the two apart. The gate (`cycle_gate` g,
off by default) declares a point outside outright at query time; the body fill (`body_fill`, off
by default) declares a point well inside the posed body inside (`ngif_train.model.body_fill`).
w' = w summed down the kinematic chain (`pose_chain`; without it w' = w, the paper's w∘θ).
Everything is batched tensor code without data-dependent control flow, so it traces to ONNX.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from ngif_train.body.body_model import BodyModel
from ngif_train.body.skeleton import Skeleton, SkeletonData
from ngif_train.body.smpl_tree import NUM_BETAS, NUM_JOINTS
from ngif_train.model.affine import apply_3x3, repose, unpose
from ngif_train.model.anchor_prior import AnchorPrior
from ngif_train.model.body_fill import BodyFill
from ngif_train.model.config import ConfigError, ModelConfig, PriorConfig
from ngif_train.model.features import (
    chain_matrix,
    joint_distances,
    joint_frames,
    l1_normalised,
    root_down,
    root_frame,
    weighted_pose,
)
from ngif_train.model.fields import Field
from ngif_train.model.part_skinning import PartSkinning
from ngif_train.model.shape_map import ShapeMap
from ngif_train.model.skinning_prior import SkinningPrior

POSE_COND_DIM = 3 * (NUM_JOINTS - 1)  # w∘θ without the root
GRAVITY_DIM = 3  # gravity's direction in the root frame (`gravity_input`)
_NORMAL_EPS = 1e-12
_GATE_FLOOR = 0.02  # m: the cycle distance's canonical weights need no sharp part boundaries (and a
# sharp kernel would make the gate jump with float round-off where two parts tie)
_CYCLE_SCALE = 0.1  # m: the cycle distance as f_CSDF's input, c / this
_PRIOR_EPS = 1e-3  # log(w_prior + ε): a joint the prior rules out can still be reached by the residual


def conditioning_dim(config: ModelConfig) -> int:
    """Width of f_def's conditioning, which f_CSDF and f_norm share before the cycle distance:
    w'∘θ, gravity (`gravity_input`), the 24 joint distances and β (`betas_input`)."""
    return POSE_COND_DIM + GRAVITY_DIM * config.gravity_input + NUM_JOINTS + NUM_BETAS * config.betas_input


@dataclass
class Query:
    """Everything one batched query computes (normals only when asked for)."""

    sdf: torch.Tensor  # (B, N)
    weights: torch.Tensor  # (B, N, 24)
    residual: torch.Tensor | None  # (B, N, 24) f_w's bounded residual on the prior, None without one
    canonical: torch.Tensor  # (B, N, 3) p̄ (with `shape_map`, in the mean shape's rest pose)
    delta: torch.Tensor | None  # (B, N, 3) Δp̄ (+ shape displacement), None when not run
    normals: torch.Tensor | None  # (B, N, 3) posed-space unit normals


def safe_normalise(v: torch.Tensor) -> torch.Tensor:
    """Unit vectors along v (..., 3); a zero vector becomes +z instead of NaN."""
    norm = torch.sqrt((v * v).sum(-1, keepdim=True) + _NORMAL_EPS**2)
    fallback = torch.cat([torch.zeros_like(v[..., :2]), torch.ones_like(v[..., 2:])], -1)
    return torch.where(norm > 2 * _NORMAL_EPS, v / norm, fallback)


class NeuralGIF(torch.nn.Module):
    """Neural-GIF for one body skeleton; the networks set in `config` (None switches one off)."""

    def __init__(self, config: ModelConfig, skeleton: SkeletonData) -> None:
        super().__init__()
        self.config = config
        self.skeleton = Skeleton(skeleton)
        shape_dims = NUM_BETAS if config.betas_input else 0
        cond = conditioning_dim(config)
        prior = config.skinning_prior if config.skinning else None
        self.cycle_feature = config.cycle_feature and prior is not None
        sdf_cond = cond + int(self.cycle_feature)
        self.skinning: Field | PartSkinning | None = None
        if config.skinning and config.skinning_parts:
            self.skinning = PartSkinning(config.skinning, config)
        elif config.skinning:
            self.skinning = Field(config.skinning, config, NUM_JOINTS + shape_dims, NUM_JOINTS)
        self.displacement = Field(config.displacement, config, cond, 3) if config.displacement else None
        self.sdf_net = Field(config.sdf, config, sdf_cond, 1)
        self.normal_net = Field(config.normals, config, sdf_cond, 3) if config.normals else None
        self.shape_net = (
            Field(config.shape_displacement, config, NUM_BETAS, 3) if config.shape_displacement else None
        )
        self.shape_map = ShapeMap() if config.shape_map else None
        if config.pose_chain:
            self.register_buffer("chain", chain_matrix(self.skeleton.parents), persistent=False)
        self.prior = None  # the capsules: the mapping's prior without anchors, and the cycle distance's
        self.anchor_prior = None
        shapes = config.betas_input
        if prior is not None and prior.anchors:
            self.anchor_prior = AnchorPrior(prior, shapes)
            self.prior = SkinningPrior(PriorConfig(), shapes)
        elif prior is not None:
            self.prior = SkinningPrior(prior, shapes)
        self.body_fill = BodyFill(config.body_fill, shapes) if config.body_fill else None
        for field in (self.displacement, self.shape_net):
            if field is not None:
                field.mlp.zero_output()
        if self.prior is not None and isinstance(self.skinning, Field):
            self.skinning.mlp.zero_output()  # start from the prior itself

    def skinning_weights(
        self, points: torch.Tensor, joints: torch.Tensor, transforms: torch.Tensor, betas: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Blend weights (B, N, 24) of posed points (B, N, 3) of bodies of shape betas (B, 10), and
        f_w's residual on the prior."""
        if self.skinning is None:
            raise ValueError("this model has no skinning network: pass the blend weights explicitly")
        if isinstance(self.skinning, PartSkinning):
            logits = self.skinning(joint_frames(points, joints, transforms))
        else:
            local = root_frame(points, joints, transforms)
            cond = self._with_shape(l1_normalised(joint_distances(points, joints)), betas)
            logits = self.skinning(local, cond)
        if self.config.skinning_prior is None:
            return torch.softmax(logits, -1), None
        bound = self.config.skinning_prior.residual_bound
        residual = bound * torch.tanh(logits / bound)
        prior = self.prior_weights(points, transforms, betas)
        return torch.softmax(torch.log(prior + _PRIOR_EPS) + residual, -1), residual

    def _with_shape(self, cond: torch.Tensor, betas: torch.Tensor) -> torch.Tensor:
        """Per-point conditioning (B, N, C), with β (B, 10) appended in a multi-shape model."""
        if not self.config.betas_input:
            return cond
        return torch.cat([cond, betas[:, None, :].expand(-1, cond.shape[1], -1)], -1)

    def _shape(self, betas: torch.Tensor) -> torch.Tensor | None:
        """β for the priors: only a multi-shape model's priors depend on it."""
        return betas if self.config.betas_input else None

    def set_body(self, vertices: np.ndarray, weights: np.ndarray, faces: np.ndarray | None = None) -> None:
        """Fit the priors (and the body fill, which needs the mesh's faces (F, 3)) to the subject's
        canonical body: vertices (V, 3), skinning weights (V, 24)."""
        for prior in (self.prior, self.anchor_prior):
            if prior is not None:
                prior.set_body(vertices, weights)
        if self.body_fill is not None:
            if faces is None:
                raise ValueError("the body fill needs the body mesh's faces")
            self.body_fill.set_body(vertices, faces, weights)

    def set_bodies(self, bodies: Sequence[BodyModel]) -> None:
        """Fit the priors to the training bodies: one for a single-shape model; for a multi-shape
        one, any number of bodies of one mesh topology (their geometry linear in β)."""
        if not self.config.betas_input:
            if len(bodies) != 1:
                raise ConfigError(f"{len(bodies)} body shapes need a multi-shape model (model.betas_input)")
            self.set_body(bodies[0].vertices, bodies[0].weights, bodies[0].faces)
            return
        if len({b.vertices.shape for b in bodies}) != 1:
            raise ConfigError("the training bodies must share one mesh topology (same vertex count)")
        betas = np.stack([b.betas for b in bodies])
        vertices = np.stack([b.vertices for b in bodies])
        weights = np.stack([b.weights for b in bodies])
        for prior in (self.prior, self.anchor_prior, self.shape_map):
            if prior is not None:
                prior.set_shapes(betas, vertices, weights)
        if self.body_fill is not None:
            self.body_fill.set_shapes(bodies)

    def prior_weights(
        self, points: torch.Tensor, transforms: torch.Tensor, betas: torch.Tensor
    ) -> torch.Tensor:
        """The mapping prior's weights (B, N, 24) of posed points (B, N, 3) of shapes betas (B, 10)."""
        if self.anchor_prior is not None:
            return self.anchor_prior(points, transforms, self._shape(betas))
        assert self.prior is not None
        return self.prior(points, transforms, betas=self._shape(betas))

    def cycle_distance(
        self, points: torch.Tensor, canonical: torch.Tensor, transforms: torch.Tensor, betas: torch.Tensor
    ) -> torch.Tensor:
        """‖LBS(p̄, w_prior^rest(p̄)) − p‖ (B, N): how far the un-posed point p̄, re-posed with the
        prior's weights *at its canonical place*, lands from the posed point p. Small on the body
        and on clothing that moves with it; large where blending transforms of differently posed
        bones folded free space into the canonical body (a ghost)."""
        rest = torch.eye(4, dtype=points.dtype, device=points.device).expand(transforms.shape)
        assert self.prior is not None
        weights = self.prior(canonical, rest, floor=_GATE_FLOOR, betas=self._shape(betas))
        back = repose(canonical, weights, transforms)
        return torch.sqrt(((back - points) ** 2).sum(-1) + _NORMAL_EPS)

    def blend_weights(
        self, points: torch.Tensor, joints: torch.Tensor, transforms: torch.Tensor, betas: torch.Tensor
    ) -> torch.Tensor:
        """f_w's blend weights (B, N, 24) of posed points (B, N, 3) of shapes betas (B, 10)."""
        return self.skinning_weights(points, joints, transforms, betas)[0]

    def query(
        self,
        points: torch.Tensor,
        pose: torch.Tensor,
        betas: torch.Tensor,
        transl: torch.Tensor,
        *,
        weights: torch.Tensor | None = None,
        displacement: bool = True,
        normals: bool = False,
        gate: bool = True,
    ) -> Query:
        """Batched query: points (B, N, 3), pose (B, 72), betas (B, 10), transl (B, 3), world metres.

        `weights` (B, N, 24) replace f_w (ablation a); `displacement=False` skips f_def and
        f_def-β (training stages before they are switched on); `normals` runs f_norm; `gate=False`
        leaves out the query-time bounds, the cycle gate and the body fill (training fits the
        networks' own SDF).
        """
        joints, transforms = self.skeleton(pose, betas, transl)
        residual = None
        if weights is None:
            weights, residual = self.skinning_weights(points, joints, transforms, betas)
        own, inv_rot = unpose(points, weights, transforms)  # the body's own rest pose
        canonical, inv_shape = own, None
        if self.shape_map is not None:
            canonical, inv_shape = self.shape_map(own, weights, betas)
            rest = self.skeleton.joints_rest(self.shape_map.mean_betas.expand_as(betas))
        else:
            rest = self.skeleton.joints_rest(betas)
        pose_cond = weighted_pose(weights @ self.chain if self.config.pose_chain else weights, pose)
        if self.config.gravity_input:
            down = root_down(transforms)[:, None, :].expand(-1, points.shape[1], -1)
            pose_cond = torch.cat([pose_cond, down], -1)
        origin = rest[:, None, 0]
        delta = None
        if displacement and (self.displacement is not None or self.shape_net is not None):
            delta = torch.zeros_like(canonical)
            if self.displacement is not None:
                cond = self._with_shape(torch.cat([pose_cond, joint_distances(canonical, rest)], -1), betas)
                delta = delta + self.displacement(canonical - origin, cond)
            if self.shape_net is not None:
                shape = betas[:, None, :].expand(-1, points.shape[1], -1)
                delta = delta + self.shape_net(canonical - origin, shape)
        q = canonical if delta is None else canonical + delta
        gated = gate and self.config.cycle_gate is not None and self.prior is not None
        cycle = self.cycle_distance(points, own, transforms, betas) if gated or self.cycle_feature else None
        cond = torch.cat([pose_cond, joint_distances(q, rest)], -1)
        if self.cycle_feature:
            assert cycle is not None
            cond = torch.cat([cond, cycle[..., None] / _CYCLE_SCALE], -1)
        cond = self._with_shape(cond, betas)  # β last in every network's input
        sdf = self.sdf_net(q - origin, cond)[..., 0]
        if gated:
            assert cycle is not None and self.config.cycle_gate is not None
            sdf = torch.maximum(sdf, cycle - self.config.cycle_gate)
        if gate and self.body_fill is not None:
            sdf = torch.minimum(sdf, self.body_fill(points, transforms, self._shape(betas)))
        normal = None
        if normals:
            if self.normal_net is None:
                raise ValueError("this model has no normal network")
            canonical_normal = self.normal_net(q - origin, cond)
            if inv_shape is not None:  # the map's 3×3 applies before the pose's
                canonical_normal = apply_3x3(inv_shape.transpose(-1, -2), canonical_normal)
            # Normals map with the inverse transpose of the blended 3×3 (a rotation when rigid).
            normal = safe_normalise(apply_3x3(inv_rot.transpose(-1, -2), canonical_normal))
        return Query(
            sdf=sdf, weights=weights, residual=residual, canonical=canonical, delta=delta, normals=normal
        )

    def sdf(
        self, points: torch.Tensor, pose: torch.Tensor, betas: torch.Tensor, transl: torch.Tensor
    ) -> torch.Tensor:
        """Signed distance (N,) (metres, negative inside) of world points (N, 3) for one body
        pose (72,), shape (10,) and translation (3,): the SDF-only path of a grid query."""
        return self.query(points[None], pose[None], betas[None], transl[None]).sdf[0]

    def sdf_and_normals(
        self, points: torch.Tensor, pose: torch.Tensor, betas: torch.Tensor, transl: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Signed distance (N,) and posed-space unit normals (N, 3), as `sdf`."""
        out = self.query(points[None], pose[None], betas[None], transl[None], normals=True)
        assert out.normals is not None
        return out.sdf[0], out.normals[0]

    def forward(
        self, points: torch.Tensor, pose: torch.Tensor, betas: torch.Tensor, transl: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """`sdf_and_normals` (what the exporter traces)."""
        return self.sdf_and_normals(points, pose, betas, transl)
