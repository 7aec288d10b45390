"""Tight clothing built around the posed body: a short-sleeved shirt and shorts, as closed solids.

Each piece is a tube of rings around a bone's axis: the shirt's torso along the spine, its sleeves
along the upper arms, the shorts' seat along the pelvis (spanning the thighs' tops) and its legs
along the thighs. A ring follows the convex hull of the body's cross-section there (the skin
skinned mainly to that bone) pushed out by the ease; along the tube the cloth spans grooves and is
smoothed, never cutting into the skin. Near a bending joint (spine, shoulder, hip; elbow and knee
where the cloth reaches them) it gathers into compression folds on the inner side of the bend,
deeper the further the joint bends from the rest pose, with phases drawn from the seed; raised
arms pull the shirt's hem up, and sleeves and legs ride up their limbs as these rise. The pieces
overlap at the joints and the scan union fuses them. None of this follows from skinning a
rest-pose garment.
"""

from dataclasses import dataclass

import numpy as np
import torch
import trimesh

from ngif_train.body.rotations import axis_angle_to_matrix
from ngif_train.body.smpl_tree import JOINT_NAMES, NUM_JOINTS, PARENTS
from ngif_train.synth.garment import closed_tube

_J = {name: i for i, name in enumerate(JOINT_NAMES)}
_SHIRT_JOINTS = [_J[n] for n in ("pelvis", "spine1", "spine2", "spine3", "left_collar", "right_collar")]
_SEAT_JOINTS = [_J[n] for n in ("pelvis", "spine1")]
_HIPS = [_J["left_hip"], _J["right_hip"]]
_SPINE = [_J[n] for n in ("pelvis", "spine1", "spine2", "spine3", "neck")]
_SMOOTH = 5  # rings: the window of the smoothing along a tube
_BRIDGE = 7  # rings: the cloth spans grooves in the skin up to this long
_LEG_TOP = 0.03  # the legs of the shorts start this far above the hip joint, inside the seat


@dataclass(frozen=True)
class TightStyle:
    """Sizes of the shirt and shorts (metres, radians) and their resolution."""

    ease: float = 0.005  # clearance over the skin
    layer: float = 0.0025  # the shirt's extra ease, where it lies over the shorts' waistband
    sleeve_length: float = 0.45  # fraction of shoulder → elbow covered by a sleeve
    leg_length: float = 0.5  # fraction of hip → knee covered by a leg of the shorts
    hem_height: float = 0.02  # the shirt's hem above the pelvis joint, along the spine
    hem_rise: float = 0.04  # the shirt's hem rises this much with both arms overhead (half at level)
    ride_up: float = 0.3  # share of a sleeve or leg that rides up with the limb overhead
    waist_height: float = 0.1  # the shorts' waistband above the pelvis joint (under the shirt)
    seat_reach: float = 0.12  # the seat spans the thighs' tops within this distance of the hips
    fold_depth: float = 0.001  # fold depth with the joints at rest
    fold_gain: float = 0.01  # extra fold depth per radian of bend
    fold_max: float = 0.015  # deepest fold
    fold_wavelength: float = 0.03  # spacing of the folds along the tube
    fold_reach: float = 0.05  # folds fade over this distance from the bending joint (std. dev.)
    spacing: float = 0.01  # ring spacing along each tube
    segments: int = 64  # vertices per ring


@dataclass(frozen=True)
class _Fold:
    """Compression folds from one bending joint: where, how deep, towards which side."""

    joint: np.ndarray  # (3,) the joint's position
    depth: float
    bend: np.ndarray  # (3,) towards the inner side of the bend, length ~ 2 sin(angle / 2)
    phase: float
    side: np.ndarray | None = None  # (3,) only the folds on this side of the tube (hips on the seat)


def tight_garment(
    vertices: np.ndarray,
    weights: np.ndarray,
    joints: np.ndarray,
    pose: np.ndarray,
    style: TightStyle = TightStyle(),
    seed: int = 0,
) -> list[trimesh.Trimesh]:
    """Closed solids of the shirt and shorts on one posed body (vertices (V, 3), joints (24, 3)).

    Six watertight, outward-oriented tubes (the shirt's torso and sleeves, the shorts' seat and
    legs) that overlap at the joints; their union with the body is the dressed surface.
    """
    rot = _global_rotations(pose)
    phases = np.random.default_rng(seed).uniform(0.0, 2 * np.pi, NUM_JOINTS)
    mass = weights.sum(1)

    def skin(joint_ids: list[int]) -> np.ndarray:
        """The vertices skinned mainly to these joints."""
        return vertices[weights[:, joint_ids].sum(1) > 0.5 * mass]

    def fold(j: int, c: int, side: np.ndarray | None = None) -> _Fold:
        """Folds at joint j from its bend: the bone j → c against where it would point, j at rest."""
        now = joints[c] - joints[j]
        now = now / np.linalg.norm(now)
        at_rest = (rot[PARENTS[j]] if PARENTS[j] >= 0 else np.eye(3)) @ rot[j].T @ now
        angle = float(np.arccos(np.clip(now @ at_rest, -1.0, 1.0)))
        depth = min(style.fold_max, style.fold_depth + style.fold_gain * angle)
        return _Fold(joints[j], depth, now - at_rest, float(phases[j]), side)

    def lift(j: int, c: int, up: np.ndarray) -> float:
        """How far the bone j → c is raised from hanging along -up: 0 hanging, 1/2 level, 1 overhead."""
        bone = joints[c] - joints[j]
        return float(0.5 + 0.5 * bone @ up / np.linalg.norm(bone))

    pelvis = joints[_J["pelvis"]]
    tubes = []
    # Shirt torso: along the best line through the spine joints, from the hem (pulled up by raised
    # arms) to over the shoulders.
    spine = joints[_SPINE]
    axis = np.linalg.svd(spine - spine.mean(0))[2][0]
    axis = axis if axis @ (spine[-1] - spine[0]) > 0 else -axis
    arms = np.mean([lift(_J[f"{x}_shoulder"], _J[f"{x}_elbow"], axis) for x in ("left", "right")])
    spine_folds = [
        fold(_J[n], _J[c]) for n, c in (("spine1", "spine2"), ("spine2", "spine3"), ("spine3", "neck"))
    ]
    tubes.append(
        _tube(
            skin(_SHIRT_JOINTS),
            pelvis,
            axis,
            (rot[_J["pelvis"]][:, 0], rot[_J["spine3"]][:, 0]),
            (style.hem_height + style.hem_rise * arms, None),
            style.ease + style.layer,
            spine_folds,
            style,
        )
    )
    # Shorts seat: along the pelvis's own up, from the crotch to the waistband, spanning the thighs' tops.
    up = rot[_J["pelvis"]][:, 1]
    seat = skin(_SEAT_JOINTS)
    crotch = float(((seat - pelvis) @ up).min()) - style.ease
    hip_folds = [
        fold(_J[h], _J[k], side=joints[_J[h]] - pelvis)
        for h, k in (("left_hip", "left_knee"), ("right_hip", "right_knee"))
    ]
    tubes.append(
        _tube(
            np.concatenate([seat, *(_near(skin([h]), joints[h], style.seat_reach) for h in _HIPS)]),
            pelvis,
            up,
            (rot[_J["pelvis"]][:, 0],) * 2,
            (crotch, style.waist_height),
            style.ease,
            hip_folds + spine_folds[:1],
            style,
            taper=3,
        )
    )
    # Sleeves and legs along their bones, riding up as the limb rises: a sleeve closes over the
    # shoulder's ball, a leg starts inside the seat.
    sides = ("left", "right")
    limbs = [(f"{x}_shoulder", f"{x}_elbow", f"{x}_wrist", None, style.sleeve_length, axis) for x in sides]
    limbs += [(f"{x}_hip", f"{x}_knee", f"{x}_ankle", -_LEG_TOP, style.leg_length, up) for x in sides]
    for root, tip, end, start, length, trunk_up in limbs:
        r, t = _J[root], _J[tip]
        bone = joints[t] - joints[r]
        ref = rot[r] @ _least_aligned(rot[r].T @ bone)
        length *= (1.0 - style.ride_up * lift(r, t, trunk_up)) * np.linalg.norm(bone)
        tubes.append(
            _tube(
                skin([r]),
                joints[r],
                bone / np.linalg.norm(bone),
                (ref, ref),
                (start, length),
                style.ease,
                [fold(r, t), fold(t, _J[end])],
                style,
            )
        )
    return tubes


def _tube(
    skin: np.ndarray,
    origin: np.ndarray,
    axis: np.ndarray,
    refs: tuple[np.ndarray, np.ndarray],
    span: tuple[float | None, float | None],
    ease: float,
    folds: list[_Fold],
    style: TightStyle,
    taper: int = 0,
) -> trimesh.Trimesh:
    """One closed tube around `skin` along origin + s·axis, over s in `span`.

    An open end (None) closes over the end of the skin; `taper` rings before the start narrow the
    tube to half its width there (a chamfer instead of a flat step where the cut crosses more skin).
    """
    s_skin = (skin - origin) @ axis
    s0 = s_skin.min() - ease if span[0] is None else span[0]
    s1 = s_skin.max() + ease if span[1] is None else span[1]
    n = max(3, int(np.ceil((s1 - s0) / style.spacing)) + 1)
    step = (s1 - s0) / (n - 1)
    s = s0 + step * np.arange(-taper, n)
    centers = origin + s[:, None] * axis
    # Ring frames: the reference direction turns from refs[0] to refs[1] along the tube.
    t = np.clip((s - s0) / (s1 - s0), 0.0, 1.0)[:, None]
    u = (1 - t) * refs[0] + t * refs[1]
    u = u - (u @ axis)[:, None] * axis
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(axis, u)
    theta = np.linspace(0.0, 2 * np.pi, style.segments, endpoint=False)
    dirs = np.cos(theta)[None, :, None] * u[:, None] + np.sin(theta)[None, :, None] * v[:, None]  # (R, S, 3)

    main = slice(taper, None)
    radius = _hull_radius(skin, s_skin, centers[main], s[main], u[main], v[main], theta, 1.01 * step, ease)
    radius = _smooth_above(_closing(radius, _BRIDGE), _SMOOTH)
    shrink = 1.0 - 0.5 * np.arange(taper, 0, -1) / max(taper, 1)
    radius = np.concatenate([shrink[:, None] * radius[:1], radius])
    for f in folds:
        radius = radius + _fold_offset(f, centers, axis, s, dirs, style)
    wall = (centers[:, None] + radius[..., None] * dirs).reshape(-1, 3)
    return closed_tube(wall, centers[0], centers[-1], len(s), style.segments)


def _hull_radius(
    skin: np.ndarray,
    s_skin: np.ndarray,
    centers: np.ndarray,
    s: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    theta: np.ndarray,
    band: float,
    ease: float,
) -> np.ndarray:
    """(rings, segments): the reach in each ring direction of the skin's cross-section, offset by `ease`.

    The cross-section is the convex hull of the skin within `band` of the ring's plane (and of the
    ring's centre): the support h(φ) of those points along 2·segments directions, pushed out by
    `ease`, bounds it by half-planes, and a ray at θ leaves it at min over φ of h(φ) / cos(θ − φ).
    """
    phi = np.linspace(0.0, 2 * np.pi, 2 * len(theta), endpoint=False)
    normals = np.stack([np.cos(phi), np.sin(phi)], 1)  # (2S, 2)
    cos = np.cos(theta[:, None] - phi[None])  # (S, 2S)
    facing = cos > 1e-6
    radius = np.zeros((len(s), len(theta)))
    for k in range(len(s)):
        d = skin[np.abs(s_skin - s[k]) <= band] - centers[k]
        xy = np.stack([d @ u[k], d @ v[k]], 1)
        support = (xy @ normals.T).max(0, initial=0.0) + ease  # (2S,), the centre counts as a point
        radius[k] = np.where(facing, support[None] / np.where(facing, cos, 1.0), np.inf).min(1)
    return radius


def _closing(a: np.ndarray, width: int) -> np.ndarray:
    """Fill dips along the tube (axis 0) narrower than `width` rings, as cloth spans a groove.

    A morphological closing whose windows are cut at the tube's ends, so the ends keep their shape.
    """
    p = np.pad(a, [(width - 1, width - 1), (0, 0)], constant_values=-np.inf)
    top = np.lib.stride_tricks.sliding_window_view(p, width, axis=0).max(-1)  # every window touching a ring
    return np.lib.stride_tricks.sliding_window_view(top, width, axis=0).min(-1)


def _smooth_above(a: np.ndarray, width: int, cap: float = 0.003) -> np.ndarray:
    """Smooth along the tube (axis 0) without going below `a`: a running mean lifted by its deficit.

    The mean's window is symmetric and shrinks to nothing at the tube's ends; the lift is capped at
    `cap`, so steep stretches (a rounded end) keep their raw shape instead of being puffed up.
    """
    half = width // 2
    n = len(a)
    reach = np.minimum(np.minimum(np.arange(n), np.arange(n)[::-1]), half)

    def mean(x: np.ndarray) -> np.ndarray:
        c = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x, 0)])
        k = np.arange(n)
        return (c[k + reach + 1] - c[k - reach]) / (2 * reach + 1)[:, None]

    base = mean(a)
    deficit = np.pad(np.clip(a - base, 0.0, cap), [(half, half), (0, 0)])
    lift = np.lib.stride_tricks.sliding_window_view(deficit, width, axis=0).max(-1)  # full windows
    return np.maximum(base + mean(lift), a)


def _fold_offset(
    fold: _Fold, centers: np.ndarray, axis: np.ndarray, s: np.ndarray, dirs: np.ndarray, style: TightStyle
) -> np.ndarray:
    """(rings, segments) outward offset: ridges around the tube, crowded on the inner side of the bend."""
    dist = s - (fold.joint - centers[0]) @ axis - s[0]  # along the tube, from the joint
    reach = np.exp(-0.5 * (dist / style.fold_reach) ** 2)[:, None]
    inner = fold.bend - (fold.bend @ axis) * axis
    strength = min(1.0, float(np.linalg.norm(inner)) / 0.3)  # how one-sided the folds are
    facing = dirs @ (inner / max(np.linalg.norm(inner), 1e-9))  # (R, S) cosine to the inner side
    around = (1 - strength) + strength * np.clip(facing, 0.0, None) ** 2
    if fold.side is not None:
        side = fold.side - (fold.side @ axis) * axis
        around = around * np.clip(0.5 + dirs @ (side / np.linalg.norm(side)), 0.0, 1.0)
    # Ridges bow towards the joint on the inner side (chevrons), as bunched cloth does.
    wave = 0.5 + 0.5 * np.sin(2 * np.pi * dist[:, None] / style.fold_wavelength + fold.phase + 1.5 * facing)
    return fold.depth * reach * around * wave


def _global_rotations(pose: np.ndarray) -> np.ndarray:
    """World rotations (24, 3, 3) of the joints for an SMPL pose (72,)."""
    local = axis_angle_to_matrix(torch.as_tensor(np.asarray(pose, np.float64).reshape(NUM_JOINTS, 3))).numpy()
    world = np.empty_like(local)
    for j, p in enumerate(PARENTS):
        world[j] = local[j] if p < 0 else world[p] @ local[j]
    return world


def _near(points: np.ndarray, center: np.ndarray, reach: float) -> np.ndarray:
    """The points within `reach` of `center`."""
    return points[np.linalg.norm(points - center, axis=1) < reach]


def _least_aligned(direction: np.ndarray) -> np.ndarray:
    """The coordinate axis most nearly perpendicular to `direction` (a ring's reference)."""
    return np.eye(3)[np.argmin(np.abs(direction))]
