"""A skinning-weight prior of posed points from the posed body itself: its softly nearest anchors.

`anchors` body vertices, spread evenly over the canonical body (farthest-point sampling), keep
their own skinning weights W_v. In a pose they are skinned with those weights (in the graph, from
the pose's transforms), and a posed point p takes

    w_prior(p) = Σ_v k_v(p) W_v,   k(p) = softmax(−(d_v − d_min) / h),   h = floor + spread · d_min,

with d_v = ‖p − a_v(θ)‖: on and near the body it is the body's own weights (the nearest-vertex
weights of ablation a, smoothed over the anchors within ≈ `floor`), so un-posing a point of
tight clothing is exact in every pose, seen or not; farther away the kernel widens and blends the
limbs around the point. With `arm_reach` r, where the legs are nearer than the torso, an arm
anchor's distance grows beyond r by `ARM_FALLOFF` × (its weight on the arm joints) × (d_v − r): a
hand holds the points within r of it and no more, so a dress it hovers over (a sitting body's
hands beside its lap) is un-posed with the legs that shape it, not carried off with the hand.
Unlike the capsule prior (`ngif_train.model.skinning_prior`), it keeps the
body's wide blends across the joints, which clothing that moves with the skin follows. Per point
it costs a (3 × V) and a (V × 24) matrix product (≈ 0.055 MFLOP at V = 1024); it traces to
standard ONNX.

A multi-shape prior (`shapes=True`) keeps each anchor's canonical place as a linear function of β,
fitted over the training bodies (`shape_fit`), and moves the anchors with the query's β.
"""

import numpy as np
import torch

from ngif_train.body.smpl_tree import JOINT_NAMES, NUM_BETAS, NUM_JOINTS
from ngif_train.model.affine import repose
from ngif_train.model.config import PriorConfig
from ngif_train.model.features import DIST_EPS, squared_distances
from ngif_train.model.shape_fit import fit_linear_in_betas


def _joints(*kinds: str) -> tuple[int, ...]:
    """Indices of the SMPL joints whose name ends in one of `kinds` (both sides)."""
    return tuple(i for i, name in enumerate(JOINT_NAMES) if name.split("_")[-1] in kinds)


ARM_JOINTS = _joints("shoulder", "elbow", "wrist", "hand")
LEG_JOINTS = _joints("pelvis", "hip", "knee", "ankle", "foot")
TORSO_JOINTS = tuple(sorted(set(range(NUM_JOINTS)) - set(ARM_JOINTS) - set(LEG_JOINTS)))  # spine to head
ARM_FALLOFF = 10.0  # metres of kernel distance per metre beyond the arm's reach
_YIELD_SOFTNESS = 0.01  # m: how sharply "the legs are nearer than the torso" turns on
_FAR = 100.0  # m: a distance no query reaches, to leave anchors out of a nearest search
_KERNEL_REACH = 80.0  # kernel widths: e^−80 ≈ 1.8e-35, a normal float32 (≥ 1.2e-38)


def farthest_points(vertices: np.ndarray, count: int) -> np.ndarray:
    """Indices (count,) of vertices (V, 3) chosen by farthest-point sampling from vertex 0."""
    if count >= len(vertices):
        return np.arange(len(vertices))
    chosen = np.zeros(count, dtype=np.int64)
    distance = np.full(len(vertices), np.inf)
    for i in range(1, count):
        distance = np.minimum(distance, np.linalg.norm(vertices - vertices[chosen[i - 1]], axis=1))
        chosen[i] = int(distance.argmax())
    return chosen


class AnchorPrior(torch.nn.Module):
    """Prior blend weights (B, N, 24) of posed points from the body's posed anchor vertices."""

    def __init__(self, config: PriorConfig, shapes: bool = False) -> None:
        super().__init__()
        self.config = config
        self.register_buffer("anchors", torch.zeros(config.anchors, 3))  # canonical places
        self.register_buffer("anchor_weights", torch.zeros(config.anchors, NUM_JOINTS))
        # (V, 3, 10) metres per unit β; None (no state_dict entry) in a single-shape prior
        self.anchor_dirs: torch.Tensor | None
        self.register_buffer("anchor_dirs", torch.zeros(config.anchors, 3, NUM_BETAS) if shapes else None)

    @torch.no_grad()
    def set_body(self, vertices: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """Choose the anchors on a canonical body: vertices (V, 3), skinning weights (V, 24);
        returns the chosen vertices' indices."""
        index = farthest_points(np.asarray(vertices, np.float64), self.config.anchors)
        if len(index) < self.config.anchors:
            raise ValueError(f"the body has {len(index)} vertices, fewer than {self.config.anchors} anchors")
        self.anchors.copy_(torch.as_tensor(vertices[index], dtype=torch.float32))
        self.anchor_weights.copy_(torch.as_tensor(weights[index], dtype=torch.float32))
        return index

    @torch.no_grad()
    def set_shapes(self, betas: np.ndarray, vertices: np.ndarray, weights: np.ndarray) -> None:
        """Fit the anchors' places linearly in β over bodies of one topology — betas (S, 10),
        vertices (S, V, 3), weights (S, V, 24); they are chosen on the fitted body at β = 0."""
        assert self.anchor_dirs is not None, "a single-shape prior: use set_body"
        base, dirs = fit_linear_in_betas(betas, np.asarray(vertices, np.float64))
        index = self.set_body(base, np.asarray(weights, np.float64).mean(0))
        self.anchor_dirs.copy_(torch.as_tensor(dirs[index], dtype=torch.float32))

    def posed_anchors(self, transforms: torch.Tensor, betas: torch.Tensor | None = None) -> torch.Tensor:
        """The anchors (B, V, 3) skinned by transforms (B, 24, 4, 4), relative to the root's place;
        a multi-shape prior needs the bodies' betas (B, 10)."""
        batch = transforms.shape[0]
        if self.anchor_dirs is None:
            anchors = self.anchors.expand(batch, -1, -1)
        else:
            assert betas is not None, "a multi-shape prior needs betas"
            anchors = self.anchors + torch.einsum("vck,bk->bvc", self.anchor_dirs, betas)
        posed = repose(anchors, self.anchor_weights.expand(batch, -1, -1), transforms)
        return posed - transforms[:, None, 0, :3, 3]

    def kernel(
        self, points: torch.Tensor, transforms: torch.Tensor, betas: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Each anchor's share k_v(p) (B, N, V) of posed points (B, N, 3) under transforms
        (B, 24, 4, 4) (and betas (B, 10) for a multi-shape prior)."""
        root = transforms[:, None, 0, :3, 3]  # about the root: small numbers whatever the translation
        a, p = self.posed_anchors(transforms, betas).double(), (points - root).double()
        # float64: in float32 the expansion cancels near an anchor (‖p‖² ≈ 1 m², d² ≈ 1e-4 m²) and
        # would move the sharp kernel's weights by up to 1e-3
        squared = squared_distances(p, a, DIST_EPS).to(points.dtype)
        d = torch.sqrt(squared.clamp_min(DIST_EPS))
        if self.config.arm_reach is not None:
            d = d + self._arm_yield(d)
        nearest = d.min(-1, keepdim=True).values
        width = self.config.floor + self.config.spread * nearest
        # softmax(−(d − d_min)/h) = softmax(−d/h): the softmax removes its maximum itself. Anchors
        # beyond d_min + 80 h weigh e^−80 at most: capped there, no exponential underflows into
        # the subnormal floats, which onnxruntime's exp computes many times slower
        far = torch.minimum(d, nearest + _KERNEL_REACH * width)
        return torch.softmax(far * (-1.0 / width), -1)

    def _arm_yield(self, d: torch.Tensor) -> torch.Tensor:
        """What each anchor's distance d (B, N, V) gains beyond the arm reach r: ARM_FALLOFF ×
        (d − r) × its weight on the arm joints × how surely the point's nearest other anchor is the
        legs' rather than the torso's (a sigmoid of the difference of the two nearest distances over
        `_YIELD_SOFTNESS`). An arm yields to the legs only: the inside of an arm at the shoulder and
        the air around a hand raised by the head stay the arm's."""
        assert self.config.arm_reach is not None
        w = self.anchor_weights
        arm = w[:, list(ARM_JOINTS)].sum(-1)
        away_legs = _FAR * (w[:, list(LEG_JOINTS)].sum(-1) < 0.5).to(d.dtype)
        away_torso = _FAR * (w[:, list(TORSO_JOINTS)].sum(-1) < 0.5).to(d.dtype)
        legs_nearer = (d + away_torso).amin(-1) - (d + away_legs).amin(-1)
        sure = torch.sigmoid(legs_nearer / _YIELD_SOFTNESS)[..., None]
        return arm * ARM_FALLOFF * torch.relu(d - self.config.arm_reach) * sure

    def forward(
        self, points: torch.Tensor, transforms: torch.Tensor, betas: torch.Tensor | None = None
    ) -> torch.Tensor:
        """The prior's weights (B, N, 24) of posed points (B, N, 3), as `kernel`."""
        return self.kernel(points, transforms, betas) @ self.anchor_weights
