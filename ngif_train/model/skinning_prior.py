"""A smooth skinning-weight prior of posed points: which body part's capsule is nearest, softly.

Each joint's body part (the canonical vertices it skins most) is summarised by a capsule: the
segment spanned by the part along its principal axis and the median distance of its vertices to
it. In a pose, every capsule moves rigidly with its joint's transform Bⱼ; a point p takes

    w_prior(p) = softmax(−sⱼ / h),   sⱼ = ‖p − segⱼ‖ − rⱼ,   h = floor + spread · max(minⱼ sⱼ, 0),

so on the body it follows the part it lies on, where two capsules overlap (at a joint) it blends
them, and away from the body the kernel widens: free space between two legs blends both legs and a
point far from every limb keeps the weights of the part nearest to it in *this* pose. f_w then only
learns a bounded residual (`ngif_train.model.neural_gif`): in a pose it never saw the mapping stays
the body's. Where the kernel blends two differently posed bones (behind a bent knee) it can still
fold free space into the canonical body; the cycle gate (`NeuralGIF.cycle_distance`) removes that. Joints that
skin (almost) no vertex get no capsule and a prior weight of 0. Per point this is two 3 × 24
matrix products and a few (N, 24) elementwise operations, and it traces to standard ONNX.

A multi-shape prior (`shapes=True`) fits each capsule per training body and keeps its ends and
radius as linear functions of β (`shape_fit`), evaluated at the query's β.
"""

import numpy as np
import torch

from ngif_train.body.smpl_tree import NUM_BETAS, NUM_JOINTS
from ngif_train.model.config import PriorConfig
from ngif_train.model.features import squared_distances
from ngif_train.model.shape_fit import fit_linear_in_betas

_MIN_VERTICES = 20  # a joint skinning fewer vertices (most) gets no capsule
_TRIM = 0.02  # the segment spans the part's projections on its axis between these quantiles


def part_capsules(vertices: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per joint, a capsule of the canonical body part it skins most: segment ends (24, 2, 3),
    radius (24,) and whether the joint has such a part at all (24,) bool."""
    ends = np.zeros((NUM_JOINTS, 2, 3))
    radius = np.zeros(NUM_JOINTS)
    present = np.zeros(NUM_JOINTS, dtype=bool)
    owner = weights.argmax(1)
    for j in range(NUM_JOINTS):
        part = vertices[owner == j]
        if len(part) >= _MIN_VERTICES:
            ends[j], radius[j] = _capsule(part)
            present[j] = True
    return ends, radius, present


def _packed_capsules(vertices: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`part_capsules` as (24, 7) rows — start (3), end (3), radius — and which joints have one."""
    ends, radius, present = part_capsules(np.asarray(vertices, np.float64), np.asarray(weights))
    return np.concatenate([ends.reshape(NUM_JOINTS, 6), radius[:, None]], 1), present


def _capsule(piece: np.ndarray) -> tuple[np.ndarray, float]:
    """Segment ends (2, 3) and radius of a capsule around points (M, 3), along their main axis."""
    centre = piece.mean(0)
    axis = np.linalg.svd(piece - centre, full_matrices=False)[2][0]
    along = (piece - centre) @ axis
    lo, hi = np.quantile(along, [_TRIM, 1 - _TRIM])
    r = np.median(_segment_distance(piece, *(centre + np.outer([lo, hi], axis))))
    # Pull the segment's ends in by the radius, so the capsule's caps end where the piece does
    # (a fat upper arm's cap would otherwise claim the forearm of a bent elbow).
    shrink = min(r, 0.5 * (hi - lo))
    end = centre + np.outer([lo + shrink, hi - shrink], axis)
    return end, float(np.median(_segment_distance(piece, end[0], end[1])))


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = b - a
    t = np.clip((points - a) @ d / max(float(d @ d), 1e-12), 0.0, 1.0)
    return np.linalg.norm(points - a - t[:, None] * d, axis=1)


class SkinningPrior(torch.nn.Module):
    """Prior blend weights (B, N, 24) of posed points from the body parts' capsules."""

    def __init__(self, config: PriorConfig, shapes: bool = False) -> None:
        super().__init__()
        self.config = config
        self.register_buffer("starts", torch.zeros(NUM_JOINTS, 3))
        self.register_buffer("ends", torch.zeros(NUM_JOINTS, 3))
        self.register_buffer("radius", torch.zeros(NUM_JOINTS))
        self.register_buffer("absent", torch.zeros(NUM_JOINTS))  # 1 where a joint has no part
        # (24, 7, 10): start, end, radius per unit β; None (no state_dict entry) in a single-shape prior
        self.shape_dirs: torch.Tensor | None
        self.register_buffer("shape_dirs", torch.zeros(NUM_JOINTS, 7, NUM_BETAS) if shapes else None)

    @torch.no_grad()
    def set_body(self, vertices: np.ndarray, weights: np.ndarray) -> None:
        """Fit the capsules to a canonical body: vertices (V, 3), skinning weights (V, 24)."""
        self._set(*_packed_capsules(vertices, weights))

    @torch.no_grad()
    def set_shapes(self, betas: np.ndarray, vertices: np.ndarray, weights: np.ndarray) -> None:
        """Fit the capsules to each of several canonical bodies — betas (S, 10), vertices (S, V, 3),
        weights (S, V, 24) — and their ends and radii linearly in β; a joint has a capsule if it
        has a part in every body."""
        assert self.shape_dirs is not None, "a single-shape prior: use set_body"
        fits = [_packed_capsules(v, w) for v, w in zip(vertices, weights, strict=True)]
        base, dirs = fit_linear_in_betas(betas, np.stack([c for c, _ in fits]))
        self._set(base, np.all([p for _, p in fits], 0))
        self.shape_dirs.copy_(torch.as_tensor(dirs, dtype=torch.float32))

    def _set(self, capsules: np.ndarray, present: np.ndarray) -> None:
        """Store capsules (24, 7): start (3), end (3), radius, and which joints have one (24,)."""
        for buffer, value in zip(
            (self.starts, self.ends, self.radius, self.absent),
            (capsules[:, :3], capsules[:, 3:6], capsules[:, 6], ~present),
            strict=True,
        ):
            buffer.copy_(torch.as_tensor(value, dtype=torch.float32))

    def _capsules(self, betas: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Canonical segment starts and directions, broadcast against (B, 24, 3, 3) rotations, and
        radii against (B, N, 24): those of `betas` (B, 10) for a multi-shape prior."""
        if self.shape_dirs is None:
            return self.starts[None, :, None, :], (self.ends - self.starts)[None, :, None, :], self.radius
        assert betas is not None, "a multi-shape prior needs betas"
        c = torch.cat([self.starts, self.ends, self.radius[:, None]], 1)
        c = c + torch.einsum("jck,bk->bjc", self.shape_dirs, betas)  # (B, 24, 7)
        return c[:, :, None, :3], (c[..., 3:6] - c[..., :3])[:, :, None, :], c[:, None, :, 6]

    def surface_distance(
        self, points: torch.Tensor, transforms: torch.Tensor, betas: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Signed distance (B, N, 24) of posed points (B, N, 3) to each posed capsule's surface."""
        rot, trans = transforms[..., :3, :3], transforms[..., :3, 3]  # each capsule moves with its joint
        starts, directions, radius = self._capsules(betas)
        a = (rot * starts).sum(-1) + trans  # posed segment starts (B, 24, 3)
        d = (rot * directions).sum(-1)  # posed directions
        origin = trans[:, :1]  # about the root: small numbers whatever the translation
        p, a = points - origin, a - origin
        pa = p @ d.transpose(1, 2) - (a * d).sum(-1)[:, None]  # (p − a)·d, (B, N, 24)
        dd = (d * d).sum(-1)[:, None].clamp_min(1e-12)
        t = (pa / dd).clamp(0.0, 1.0)
        pa2 = squared_distances(p, a)
        squared = (pa2 - 2 * t * pa + t * t * dd).clamp_min(0.0)
        return torch.sqrt(squared + 1e-12) - radius

    def forward(
        self,
        points: torch.Tensor,
        transforms: torch.Tensor,
        floor: float | None = None,
        betas: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """The prior's weights; `floor` overrides the kernel's width on the body; betas (B, 10)
        for a multi-shape prior."""
        s = self.surface_distance(points, transforms, betas) + 1e3 * self.absent  # no part: never nearest
        nearest = s.min(-1, keepdim=True).values
        width = (self.config.floor if floor is None else floor) + self.config.spread * nearest.clamp_min(0.0)
        return torch.softmax(s * (-1.0 / width), -1)  # = softmax(−(s − nearest)/width)
