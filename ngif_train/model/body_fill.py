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

A multi-shape fill (`shapes=True`) keeps each anchor's canonical place and normal as linear
functions of β, fitted over the training bodies (`shape_fit`, as the anchor prior does), chosen on
the fitted body at β = 0 (its margins too), and moves them with the query's β.

Anchors are chosen where nothing buries them in the rest pose, but a pose pushes parts into each
other at the joints (sitting, the thighs' upper ends go into the pelvis). A point inside the pelvis
then has a thigh anchor nearest, lies above its plane and is not filled. With `pose_burial`, each
request first drops the anchors that lie under another part's anchor plane (within the cone, at any
depth: h + λ (r + h) < 0 from the nearest anchor of any other part), so the nearest anchor of
such a point is one of its own part's. Once per pose (a V × V product), not per point.
"""

from collections.abc import Sequence

import numpy as np
import torch
import trimesh

from ngif_train.body.body_model import BodyModel
from ngif_train.body.parts import body_parts, part_vertex_normals
from ngif_train.body.skinning import blend_transforms
from ngif_train.body.smpl_tree import NUM_BETAS, NUM_JOINTS
from ngif_train.data.sdf import winding_number
from ngif_train.model.affine import apply_3x3
from ngif_train.model.anchor_prior import farthest_points
from ngif_train.model.config import BodyFillConfig
from ngif_train.model.features import squared_distances
from ngif_train.model.first_argmin import first_argmin
from ngif_train.model.shape_fit import fit_linear_in_betas

_BURIED = 0.5  # winding number of another part above this: the vertex lies inside that part
_AWAY = 1000.0  # m: where a buried anchor goes, so that no point has it nearest
_APART = 1e6  # m²: added to the squared distance between two anchors of one part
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

    def __init__(self, config: BodyFillConfig, shapes: bool = False) -> None:
        super().__init__()
        self.config = config
        self.register_buffer("anchors", torch.zeros(config.anchors, 3))  # canonical places
        self.register_buffer("normals", torch.zeros(config.anchors, 3))  # canonical outward normals
        self.register_buffer("anchor_weights", torch.zeros(config.anchors, NUM_JOINTS))
        self.register_buffer("margin", torch.zeros(config.anchors))  # m per anchor; _NEVER on thin parts
        # (V, 3, 10) per unit β of the places and normals; None (no state_dict entry) for one shape
        self.anchor_dirs: torch.Tensor | None
        self.normal_dirs: torch.Tensor | None
        for name in ("anchor_dirs", "normal_dirs"):
            self.register_buffer(name, torch.zeros(config.anchors, 3, NUM_BETAS) if shapes else None)
        self.part: torch.Tensor | None  # (V,) each anchor's body part, with `pose_burial`
        self.register_buffer("part", torch.zeros(config.anchors) if config.pose_burial else None)

    @torch.no_grad()
    def set_body(self, vertices: np.ndarray, faces: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """Choose the anchors on a canonical body: vertices (V, 3), faces (F, 3) of closed parts,
        skinning weights (V, 24); returns the chosen vertices' indices."""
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
        if self.part is not None:
            label = np.zeros(len(vertices))
            for k, part in enumerate(parts):
                label[np.unique(faces[part])] = k
            self.part.copy_(torch.as_tensor(label[index], dtype=torch.float32))
        return index

    @torch.no_grad()
    def set_shapes(self, bodies: Sequence[BodyModel]) -> None:
        """Fit the anchors' places and normals linearly in β over canonical bodies of one mesh
        topology; they are chosen on the fitted body at β = 0."""
        assert self.anchor_dirs is not None and self.normal_dirs is not None, "one shape: use set_body"
        betas = np.stack([b.betas for b in bodies])
        base, dirs = fit_linear_in_betas(betas, np.stack([b.vertices for b in bodies]).astype(np.float64))
        faces = bodies[0].faces
        index = self.set_body(base, faces, np.mean([b.weights for b in bodies], 0))
        parts = body_parts(faces)
        normals = np.stack([part_vertex_normals(b.vertices, faces, parts)[index] for b in bodies])
        self.normal_dirs.copy_(torch.as_tensor(fit_linear_in_betas(betas, normals)[1], dtype=torch.float32))
        self.anchor_dirs.copy_(torch.as_tensor(dirs[index], dtype=torch.float32))

    def posed(
        self, transforms: torch.Tensor, betas: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Posed anchors relative to the root's place and their unit normals, each (B, V, 3); a
        multi-shape fill needs the bodies' betas (B, 10)."""
        batch = transforms.shape[0]
        anchors, normals = self.anchors.expand(batch, -1, -1), self.normals.expand(batch, -1, -1)
        if self.anchor_dirs is not None and self.normal_dirs is not None:
            assert betas is not None, "a multi-shape fill needs betas"
            anchors = anchors + torch.einsum("vck,bk->bvc", self.anchor_dirs, betas)
            normals = normals + torch.einsum("vck,bk->bvc", self.normal_dirs, betas)
        blended = blend_transforms(self.anchor_weights.expand(batch, -1, -1), transforms)
        rot = blended[..., :3, :3]
        anchors = apply_3x3(rot, anchors) + blended[..., :3, 3]
        normals = apply_3x3(rot, normals)
        normals = normals / torch.sqrt((normals * normals).sum(-1, keepdim=True)).clamp_min(1e-6)
        anchors = anchors - transforms[:, None, 0, :3, 3]
        if self.part is not None:
            anchors = torch.where(self._buried(anchors, normals)[..., None], anchors + _AWAY, anchors)
        return anchors, normals

    def _buried(self, anchors: torch.Tensor, normals: torch.Tensor) -> torch.Tensor:
        """Whether each posed anchor (B, V) lies under the plane of the nearest anchor of any other
        part (the bound without its margin is negative there)."""
        assert self.part is not None
        # ‖aᵢ − aⱼ‖² + _APART·[same part]: one-hot keys in the product, where a (V × V) mask would
        # be folded into the graph as a constant (4 MB)
        labels = torch.arange(int(self.part.max()) + 1, dtype=self.part.dtype)
        key = (self.part[:, None] == labels).double().expand(anchors.shape[0], -1, -1) * _APART**0.5
        squared = squared_distances(anchors.double(), anchors.double(), keys=(key, key))
        nearest = first_argmin(squared)  # (B, V): the nearest anchor of another part
        return self._bound(anchors, anchors, normals, nearest) < self.margin[nearest]

    def _bound(
        self, p: torch.Tensor, anchors: torch.Tensor, normals: torch.Tensor, nearest: torch.Tensor
    ) -> torch.Tensor:
        """f (B, N) of points p (B, N, 3) from their anchors `nearest` (B, N)."""
        index = nearest[..., None].expand(-1, -1, 3)
        offset = p - torch.gather(anchors, 1, index)
        height = (offset * torch.gather(normals, 1, index)).sum(-1)
        reach = torch.sqrt((offset * offset).sum(-1) + 1e-12)
        return self.margin[nearest] + height + self.config.cone * (reach + height)

    def forward(
        self, points: torch.Tensor, transforms: torch.Tensor, betas: torch.Tensor | None = None
    ) -> torch.Tensor:
        """f (B, N) of posed points (B, N, 3) under joint transforms (B, 24, 4, 4) (and betas
        (B, 10) for a multi-shape fill)."""
        anchors, normals = self.posed(transforms, betas)
        p = points - transforms[:, None, 0, :3, 3]  # about the root: small numbers whatever the place
        nearest = first_argmin(squared_distances(p.double(), anchors.double()))  # (B, N)
        return self._bound(p, anchors, normals, nearest)
