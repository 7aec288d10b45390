"""The posed body's interior is solid: a query-time bound d ← min(d, f) from the posed body itself.

Clothing lies on or outside the body, so every point well inside the posed body is inside the
clothed surface, whatever the learned field says. The learned field can be wrong there: where
bones bend (a sitting hip), points inside the body un-pose to canonical free space (between the
legs), and f_CSDF draws sheets of surface inside the solid, joined to the outer surface, which the
served mesher's cavity fill cannot remove. The bound fills them.

`anchors` vertices spread over the canonical body's outer surface (farthest-point sampling over
the vertices that no other body part buries) keep their outward normals nᵥ and skinning weights.
In a pose they are skinned (their normals with the blended rotation), and a posed point p takes
its nearest posed anchor a, at distance r, and its signed height above a's tangent plane,
h = (p − a)·n, to give

    f(p) = mₐ + h + λ (r + h),      mₐ = `margin`, λ = `cone`:

deep under the anchor (h ≈ −r) f ≈ m − r, negative once the point is more than m inside; r + h ≥
0 grows when p lies beside the anchor rather than under it, so points outside the body that only
graze an anchor's tangent plane (beside a sharp edge) are never filled. An anchor where its part
is thinner than 2m (the hands, the ends of parts) fills nothing (mₐ = 1 m): no point lies deeper
than m inside there, and the planes of the fingers' anchors filled points beside them. On the bare
mannequin in held-out and out-of-distribution poses, 2048 anchors, m = 15 mm, λ = 1 fill about
60 % of the points more than 2 cm inside the body and none outside it (docs/model.md). The
distances are computed in float64 (the nearest anchor must not change with float32 rounding
between torch and onnxruntime). Per point: one (5 × V) product, an arg-min over V and a gather
(≈ 0.02 MFLOP at V = 2048); it traces to standard ONNX.
"""

import numpy as np
import torch
import trimesh

from ngif_train.body.parts import body_parts, part_vertex_normals
from ngif_train.body.skinning import blend_transforms
from ngif_train.body.smpl_tree import NUM_JOINTS
from ngif_train.data.sdf import winding_number
from ngif_train.model.affine import apply_3x3
from ngif_train.model.anchor_prior import farthest_points
from ngif_train.model.config import BodyFillConfig
from ngif_train.model.features import squared_distances

_BURIED = 0.5  # winding number of another part above this: the vertex lies inside that part
_NEVER = 1.0  # m: the margin of an anchor on a part thinner than twice the margin (it fills nothing)


def buried_vertices(vertices: np.ndarray, faces: np.ndarray, parts: list[np.ndarray]) -> np.ndarray:
    """Whether each vertex (V,) lies inside another closed part of the canonical body."""
    buried = np.zeros(len(vertices), dtype=bool)
    for part in parts:
        inside = winding_number(vertices, trimesh.Trimesh(vertices, faces[part], process=False)) > _BURIED
        inside[np.unique(faces[part])] = False  # a part does not bury its own vertices
        buried |= inside
    return buried


def thickness(
    vertices: np.ndarray, faces: np.ndarray, parts: list[np.ndarray], normals: np.ndarray, index: np.ndarray
) -> np.ndarray:
    """The depth (len(index),) of the vertices `index` through their own part along their inward
    normals: to the part's vertex on the opposite side (its normal turned away by more than 120°)
    nearest to that line."""
    out = np.zeros(len(index))
    for part in parts:
        used = np.unique(faces[part])
        mine = np.nonzero(np.isin(index, used))[0]
        a, na = vertices[index[mine]], normals[index[mine]]
        p, n = vertices[used], normals[used]
        offset = p[None, :, :] - a[:, None, :]  # (a, v, 3): v − a
        height = np.einsum("ak,avk->av", na, offset)  # (v − a)·n_a
        lateral = np.linalg.norm(offset - height[..., None] * na[:, None, :], axis=-1)
        opposite = (na @ n.T < -0.5) & (height < 0)
        nearest = np.where(opposite, lateral - height, np.inf).argmin(1)
        out[mine] = -height[np.arange(len(mine)), nearest]
    return out


class BodyFill(torch.nn.Module):
    """The bound f (B, N) of posed points: negative where they lie well inside the posed body."""

    def __init__(self, config: BodyFillConfig) -> None:
        super().__init__()
        self.config = config
        self.register_buffer("anchors", torch.zeros(config.anchors, 3))  # canonical places
        self.register_buffer("normals", torch.zeros(config.anchors, 3))  # canonical outward normals
        self.register_buffer("anchor_weights", torch.zeros(config.anchors, NUM_JOINTS))
        self.register_buffer("margin", torch.zeros(config.anchors))  # m per anchor; _NEVER on thin parts

    @torch.no_grad()
    def set_body(self, vertices: np.ndarray, faces: np.ndarray, weights: np.ndarray) -> None:
        """Choose the anchors on a canonical body: vertices (V, 3), faces (F, 3) of closed parts,
        skinning weights (V, 24)."""
        vertices, faces = np.asarray(vertices, np.float64), np.asarray(faces)
        parts = body_parts(faces)
        normals = part_vertex_normals(vertices, faces, parts)
        outer = np.nonzero(~buried_vertices(vertices, faces, parts))[0]
        if len(outer) < self.config.anchors:
            raise ValueError(f"the body has {len(outer)} outer vertices, fewer than {self.config.anchors}")
        index = outer[farthest_points(vertices[outer], self.config.anchors)]
        thin = thickness(vertices, faces, parts, normals, index) < 2 * self.config.margin
        margin = np.where(thin, _NEVER, self.config.margin)
        for buffer, value in zip(
            (self.anchors, self.normals, self.anchor_weights, self.margin),
            (vertices[index], normals[index], np.asarray(weights)[index], margin),
            strict=True,
        ):
            buffer.copy_(torch.as_tensor(value, dtype=torch.float32))

    def posed(self, transforms: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Posed anchors relative to the root's place and their unit normals, each (B, V, 3)."""
        batch = transforms.shape[0]
        blended = blend_transforms(self.anchor_weights.expand(batch, -1, -1), transforms)
        rot = blended[..., :3, :3]
        anchors = apply_3x3(rot, self.anchors.expand(batch, -1, -1)) + blended[..., :3, 3]
        normals = apply_3x3(rot, self.normals.expand(batch, -1, -1))
        normals = normals / torch.sqrt((normals * normals).sum(-1, keepdim=True)).clamp_min(1e-6)
        return anchors - transforms[:, None, 0, :3, 3], normals

    def forward(self, points: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
        """f (B, N) of posed points (B, N, 3) under joint transforms (B, 24, 4, 4)."""
        anchors, normals = self.posed(transforms)
        p = points - transforms[:, None, 0, :3, 3]  # about the root: small numbers whatever the place
        nearest = squared_distances(p.double(), anchors.double()).argmin(-1)  # (B, N)
        index = nearest[..., None].expand(-1, -1, 3)
        offset = p - torch.gather(anchors, 1, index)
        height = (offset * torch.gather(normals, 1, index)).sum(-1)
        reach = torch.sqrt((offset * offset).sum(-1) + 1e-12)
        return self.margin[nearest] + height + self.config.cone * (reach + height)
