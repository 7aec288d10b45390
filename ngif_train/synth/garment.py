"""A loose dress built around the posed body, as a closed solid (a watertight scan closes the hem).

The dress hangs from the waist under gravity (its axis is the world vertical through the waist),
covers the legs like a tent (each horizontal cross-section encloses the legs' cross-sections
plus ease, and never narrows below a wider one: cloth does not tuck back in), and carries folds
whose depth and phase depend on the pose (how far the legs are spread or swung, how the pelvis
turns). None of this follows from skinning a rest-pose dress with body weights: between the
legs the dress is one surface, not two.
"""

from dataclasses import dataclass

import numpy as np
import trimesh

from ngif_train.body.smpl_tree import JOINT_NAMES

_J = {name: i for i, name in enumerate(JOINT_NAMES)}
# Joints whose skin shapes the dress: the pelvis and the legs (arms may pass through it).
_SUPPORT_JOINTS = [
    _J[n]
    for n in (
        "pelvis",
        "left_hip",
        "right_hip",
        "spine1",
        "left_knee",
        "right_knee",
        "left_ankle",
        "right_ankle",
        "left_foot",
        "right_foot",
    )
]


@dataclass(frozen=True)
class DressStyle:
    """Sizes of the dress (metres, radians) and its resolution."""

    length: float = 0.62  # waist to hem, along the vertical
    waist_height: float = 0.08  # waist line above the pelvis joint
    ease: float = 0.02  # clearance over the legs
    flare: float = 0.07  # extra radius gained from waist to hem
    sink: float = 0.012  # the waist edge sits this far inside the body, joining the two
    folds: int = 9  # number of folds around the dress
    fold_depth: float = 0.006  # fold depth with the legs together
    fold_gain: float = 0.03  # extra fold depth per radian of leg spread or swing
    rings: int = 40  # horizontal rings
    segments: int = 120  # vertices per ring


def dress_mesh(
    vertices: np.ndarray,
    weights: np.ndarray,
    joints: np.ndarray,
    pose: np.ndarray,
    style: DressStyle = DressStyle(),
    seed: int = 0,
) -> trimesh.Trimesh:
    """The closed dress surface for one posed body: vertices (V, 3), skin weights (V, 24), joints (24, 3)."""
    center = joints[_J["pelvis"]] + np.array([0.0, style.waist_height, 0.0])
    # The dress frame turns with the pelvis about the vertical (folds follow the hips).
    hips = joints[_J["left_hip"]] - joints[_J["right_hip"]]
    yaw0 = np.arctan2(-hips[2], hips[0])
    angles = yaw0 + np.linspace(0.0, 2 * np.pi, style.segments, endpoint=False)
    dirs = np.stack([np.cos(angles), np.zeros_like(angles), -np.sin(angles)], -1)  # (S, 3) horizontal

    # Profile on a fine height grid, then cut each generatrix at the cloth's length: cloth that
    # goes out over a raised leg leaves less to hang below it, so the hem rises there.
    depth = np.linspace(0.0, 1.4 * style.length, 3 * style.rings)
    radius = _support_radius(vertices, weights, center, center[1] - depth, dirs, style)
    radius = radius + style.flare * (np.minimum(depth, style.length)[:, None] / style.length) ** 2
    radius, drop = _resample_by_length(radius, depth, style.length, style.rings)

    t = np.linspace(0.0, 1.0, style.rings)[:, None]
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi) + 2.0 * pose[3 * _J["pelvis"] + 1]
    fold = (style.fold_depth + style.fold_gain * _leg_spread(pose)) * t**1.5
    radius = radius + fold * (0.5 + 0.5 * np.sin(style.folds * (angles - yaw0) + phase))

    xz = center[[0, 2]] + radius[..., None] * dirs[None, :, [0, 2]]
    wall = np.concatenate([xz[..., :1], (center[1] - drop)[..., None], xz[..., 1:]], -1).reshape(-1, 3)
    top_center = np.array([center[0], center[1] + 0.05, center[2]])
    # The hem closes in a shallow dome above its lowest point, so the cap never cuts the wall.
    hem_center = np.array([center[0], center[1] - drop[-1].max() + 0.03, center[2]])
    return closed_tube(wall, top_center, hem_center, style.rings, style.segments)


def _resample_by_length(
    radius: np.ndarray, depth: np.ndarray, length: float, rings: int
) -> tuple[np.ndarray, np.ndarray]:
    """Resample (levels, S) profiles at `rings` equal cloth lengths from the waist to `length`."""
    arc = np.concatenate(
        [
            np.zeros((1, radius.shape[1])),
            np.cumsum(np.hypot(np.diff(radius, axis=0), np.diff(depth)[:, None]), 0),
        ]
    )
    s = np.linspace(0.0, length, rings)
    out_r = np.empty((rings, radius.shape[1]))
    out_d = np.empty((rings, radius.shape[1]))
    for k in range(radius.shape[1]):
        out_r[:, k] = np.interp(s, arc[:, k], radius[:, k])
        out_d[:, k] = np.interp(s, arc[:, k], depth)
    return out_r, out_d


def _support_radius(
    vertices: np.ndarray,
    weights: np.ndarray,
    center: np.ndarray,
    heights: np.ndarray,
    dirs: np.ndarray,
    style: DressStyle,
) -> np.ndarray:
    """(rings, segments) radius: support of the lower body's cross-sections, plus ease, never narrowing."""
    lower = weights[:, _SUPPORT_JOINTS].sum(1) > 0.5
    pts = vertices[lower] - center
    band = max(0.5 * abs(heights[0] - heights[1]), 0.01)
    proj = pts[:, [0, 2]] @ dirs[:, [0, 2]].T  # (P, S) extent of each point along each direction
    radius = np.empty((len(heights), dirs.shape[0]))
    floor = 0.06
    for k, h in enumerate(heights - center[1]):
        near = np.abs(pts[:, 1] - h) < band
        support = proj[near].max(0) if near.any() else np.full(dirs.shape[0], floor)
        radius[k] = np.maximum(support, floor)
    radius[0] -= style.sink
    radius[1:] += style.ease
    radius = np.maximum.accumulate(radius, axis=0)  # cloth hangs: a ring is never narrower than above
    # Smooth around each ring (circular moving average) so the dress drapes instead of creasing.
    kernel = np.ones(9) / 9
    padded = np.concatenate([radius[:, -4:], radius, radius[:, :4]], 1)
    return np.apply_along_axis(lambda r: np.convolve(r, kernel, mode="valid"), 1, padded)


def _leg_spread(pose: np.ndarray) -> float:
    """How far the legs are apart or swung (radians): drives the fold depth."""
    lh = pose[3 * _J["left_hip"] : 3 * _J["left_hip"] + 3]
    rh = pose[3 * _J["right_hip"] : 3 * _J["right_hip"] + 3]
    return float(np.linalg.norm(lh - rh))


def closed_tube(
    wall: np.ndarray, top: np.ndarray, bottom: np.ndarray, rings: int, segs: int
) -> trimesh.Trimesh:
    """A closed, outward-oriented mesh from a ring grid (rings × segs, top ring first) and two caps."""
    idx = np.arange(rings * segs).reshape(rings, segs)
    a, b = idx[:-1], np.roll(idx[:-1], -1, axis=1)
    c, d = idx[1:], np.roll(idx[1:], -1, axis=1)
    side = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    t_id, b_id = rings * segs, rings * segs + 1
    ring0, ring1 = idx[0], idx[-1]
    cap_top = np.stack([np.full(segs, t_id), ring0, np.roll(ring0, -1)], -1)
    cap_bot = np.stack([np.full(segs, b_id), np.roll(ring1, -1), ring1], -1)
    faces = np.concatenate([side, cap_top, cap_bot])
    mesh = trimesh.Trimesh(np.vstack([wall, top, bottom]), faces, process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh
