"""The motion library: parametric motion families, and the sequences drawn from them.

A *family* maps the phase φ and a parameter set (amplitudes, which leg, which direction) to joint
rotations; a *sequence* is one family with fixed parameters, a phase offset, a number of cycles
(its speed), a body turn and a frame count. `motion_frames` samples a sequence and places the body
on the floor (the lowest foot joint keeps its rest height, plus a hop where the motion has one).

Three disjoint sets of sequences (docs/data.md):
- TRAIN_MOTIONS: many sequences per family, parameters drawn from the family's ranges, and
  TWISTED_DRAWS twisted draws per family (their limbs also turned about their length: `Twist`,
  TWIST_REACH);
- TEST_MOTIONS: sequences of the same families with new amplitudes, speeds, phases, turns and
  family combinations, four of them twisted, never trained on (the paper's protocol: unseen
  sequences);
- OOD_MOTIONS: `run` and `kick`, whose amplitudes lie beyond every training range
  (out-of-distribution, reported apart, never trained on).
Every viewer preset (T-pose, A-pose, Walk, Wave, Sit) is held, with a small sway, in TRAIN_MOTIONS.
The Wave preset is held twice: `hold_wave` as the former preset (`_FORMER_WAVE_RAISE`, the forearm
in the head), which the tight and multi-shape models trained on, and `hold_wave_clear` as it is
now. INTERPENETRATING names the training sequences whose poses push one body part into another
(docs/data.md); a model's training config leaves them out (`train.exclude_motions`).
"""

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import torch

from ngif_train.body.skeleton import Skeleton, SkeletonData
from ngif_train.body.smpl_tree import JOINT_NAMES, NUM_BETAS
from ngif_train.synth.joint_limits import JOINT_LIMITS

_J = {name: i for i, name in enumerate(JOINT_NAMES)}
_FOOT_JOINTS = [_J[n] for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]
ARMS_DOWN = 1.25  # shoulder elevation (below the T-pose) of arms hanging beside the body
_ARM_JOINTS = ("left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "neck", "head")

Rotations = dict[str, np.ndarray]  # joint name → (N, 3) axis-angle
Params = dict[str, float]


def _v(x: np.ndarray | float = 0.0, y: np.ndarray | float = 0.0, z: np.ndarray | float = 0.0) -> np.ndarray:
    x, y, z = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float), np.asarray(z, float))
    return np.stack([x, y, z], -1)


def _arm(side: str, elevation, forward=0.0, elbow=0.0) -> Rotations:
    """One arm: `elevation` above the T-pose (−ARMS_DOWN hangs, 0 is the T, 1.5 overhead),
    `forward` swing (rad), `elbow` bend (rad ≥ 0)."""
    s = 1.0 if side == "left" else -1.0
    return {
        f"{side}_shoulder": _v(0, -s * np.asarray(forward), s * np.asarray(elevation)),
        f"{side}_elbow": _v(0, -s * np.asarray(elbow), 0),
    }


def _arms(elevation, forward=0.0, elbow=0.0) -> Rotations:
    return {**_arm("left", elevation, forward, elbow), **_arm("right", elevation, forward, elbow)}


def _leg(side: str, flexion, abduction=0.0, knee=0.0, ankle=0.0) -> Rotations:
    """One leg: hip `flexion` forward (negative: backward), `abduction` outward, `knee` bend."""
    s = 1.0 if side == "left" else -1.0
    return {
        f"{side}_hip": _v(-np.asarray(flexion), 0, s * np.asarray(abduction)),
        f"{side}_knee": _v(np.asarray(knee) + 0.05),
        f"{side}_ankle": _v(ankle),
    }


def _spine(bend=0.0, side=0.0, twist=0.0) -> Rotations:
    """Forward `bend`, `side` bend and `twist`, spread over the three spine joints."""
    third = _v(np.asarray(bend) / 3, np.asarray(twist) / 3, np.asarray(side) / 3)
    return {"spine1": third, "spine2": third, "spine3": third}


def _ease(phi: np.ndarray) -> np.ndarray:
    """0 → 1 → 0 over one cycle, smooth at both ends."""
    return 0.5 - 0.5 * np.cos(phi)


def _side(p: Params) -> tuple[str, str]:
    return ("left", "right") if p.get("right", 0.0) < 0.5 else ("right", "left")


# -- families --------------------------------------------------------------------------------
def _gait(phi: np.ndarray, p: Params) -> Rotations:
    """Walking or running: legs in antiphase, arms swinging against them."""
    s, c = np.sin(phi), np.cos(phi)
    return {
        **_leg("left", p["hip"] * s + 0.1 * p["hip"], 0, p["knee"] * np.clip(-c, 0, None), -0.15 * s),
        **_leg("right", -p["hip"] * s + 0.1 * p["hip"], 0, p["knee"] * np.clip(c, 0, None), 0.15 * s),
        "pelvis": _v(p["lean"], 0.1 * s),
        "spine2": _v(0.3 * p["lean"], -0.08 * s),
        **_arm("left", p["arms"], -p["swing"] * s, p["elbow"] * (1 + 0.2 * s)),
        **_arm("right", p["arms"], p["swing"] * s, p["elbow"] * (1 - 0.2 * s)),
    }


def _leg_raise(phi: np.ndarray, p: Params) -> Rotations:
    """One leg lifted front, sideways or back (`direction` 0 / 1 / 2), knee chambered on the way."""
    leg, other = _side(p)
    lift = _ease(phi)
    chamber = p["chamber"] * 4 * lift * (1 - lift)  # bent on the way, straight at the top
    direction = int(p["direction"])
    flexion = (p["height"], 0.1 * p["height"], -p["height"])[direction] * lift
    abduction = (0.0, p["height"], 0.0)[direction] * lift
    return {
        **_leg(leg, flexion, abduction, chamber + (0.4 * p["height"] * lift if direction == 2 else 0)),
        **_leg(other, 0.0, 0.0, 0.15 * lift),
        "pelvis": _v(-0.15 * flexion, 0, -0.1 * abduction * (1 if leg == "left" else -1)),
        **_spine(bend=0.3 * flexion),
        **_arms(-ARMS_DOWN + (ARMS_DOWN + p["arms"]) * lift, 0.3 * lift, 0.6 * lift),
    }


def _squat(phi: np.ndarray, p: Params) -> Rotations:
    d = p["depth"] * _ease(phi)
    return {
        **_leg("left", 1.3 * d, 0.12 * d, 1.9 * d, -0.5 * d),
        **_leg("right", 1.3 * d, 0.12 * d, 1.9 * d, -0.5 * d),
        **_spine(bend=0.4 * d),
        **_arms(-ARMS_DOWN + (ARMS_DOWN + p["arms"]) * d / max(p["depth"], 1e-6), p["forward"] * d, 0.3 * d),
    }


def _lunge(phi: np.ndarray, p: Params) -> Rotations:
    """A forward (`direction` 0) or side (1) lunge with one leg."""
    leg, other = _side(p)
    d = p["depth"] * _ease(phi)
    if p["direction"] < 0.5:
        legs = {**_leg(leg, 1.0 * d, 0, 1.3 * d, -0.3 * d), **_leg(other, -0.45 * d, 0, 0.9 * d, 0.3 * d)}
    else:
        legs = {**_leg(leg, 0.4 * d, 0.6 * d, 1.2 * d), **_leg(other, 0.0, 0.35 * d, 0.05)}
    return {**legs, **_spine(bend=0.2 * d), **_arms(-ARMS_DOWN + p["arms"] * d, 0.3 * d, 0.4 * d)}


def _sit(phi: np.ndarray, p: Params) -> Rotations:
    """Sitting down and getting up; the seat is not modelled (the feet stay on the floor)."""
    d = _ease(phi)
    return {
        **_leg("left", p["hip"] * d, 0.08 * d, p["knee"] * d),
        **_leg("right", p["hip"] * d, 0.08 * d, p["knee"] * d),
        **_spine(bend=p["lean"] * d),
        **_arms(-ARMS_DOWN + (ARMS_DOWN + p["arms"]) * d, 0.4 * d, p["elbow"] * d),
    }


def _torso(phi: np.ndarray, p: Params) -> Rotations:
    """Bows, side bends and twists of the spine (amplitudes may be zero), arms held at `arms`."""
    s = np.sin(phi)
    bow = p["bow"] * _ease(phi)
    return {
        "pelvis": _v(0.6 * bow),
        **_spine(bend=0.4 * bow, side=p["side"] * s, twist=p["twist"] * np.sin(phi + p["offset"])),
        "neck": _v(-0.3 * bow),
        **_arms(p["arms"], 0.5 * bow, p["elbow"]),
    }


def _arm_raise(phi: np.ndarray, p: Params) -> Rotations:
    """Both arms raised from beside the body to `high`, in a direction between sideways and
    forward (`forward`), the right arm `lag` behind the left."""
    out: Rotations = {}
    for side, shift in (("left", 0.0), ("right", p["lag"])):
        t = _ease(phi - shift)
        out |= _arm(side, -ARMS_DOWN + (ARMS_DOWN + p["high"]) * t, p["forward"] * t, p["elbow"] * t)
    return out


def _wave(phi: np.ndarray, p: Params) -> Rotations:
    """One arm up at `high`, the forearm waving; the other arm down; the head turning."""
    arm, other = _side(p)
    return {
        **_arm(arm, p["high"], 0.2, p["elbow"] + 0.35 * np.sin(2 * phi)),
        **_arm(other, p["low"], 0.1, 0.2),
        "neck": _v(0, p["head"] * np.sin(phi)),
    }


def _turn(phi: np.ndarray, p: Params) -> Rotations:
    """Turning the whole body about the vertical by `angle` and back, stepping a little."""
    s = np.sin(2 * phi)
    return {
        "pelvis": _v(0, p["angle"] * _ease(phi)),
        **_leg("left", 0.25 * np.clip(s, 0, None), 0, 0.5 * np.clip(s, 0, None)),
        **_leg("right", 0.25 * np.clip(-s, 0, None), 0, 0.5 * np.clip(-s, 0, None)),
        **_arms(p["arms"], 0.1, p["elbow"]),
    }


def _hold(phi: np.ndarray, p: Params) -> Rotations:
    """A viewer preset (`preset` index into PRESET_NAMES) with a small sway of the body."""
    s, c = np.sin(phi), np.cos(phi)
    sway = p["sway"]
    out = {
        key: np.broadcast_to(value, (len(phi), 3)).copy()
        for key, value in _preset(int(p["preset"]), former=not p.get("clear")).items()
    }
    for joint, axis, wave in (
        ("spine2", 2, s),
        ("left_shoulder", 2, c),
        ("right_shoulder", 2, -s),
        ("left_elbow", 1, -np.abs(s)),
        ("right_elbow", 1, np.abs(c)),
        ("left_hip", 0, s),
        ("right_hip", 0, c),
        ("neck", 1, s),
    ):
        out.setdefault(joint, np.zeros((len(phi), 3)))[:, axis] += sway * wave
    return out


# The viewer's presets (ngif_serve/static/viewer.js), as joint rotations.
PRESET_NAMES = ("T-pose", "A-pose", "Walk", "Wave", "Sit")
_D = np.pi / 180


_WAVE_RAISE = 100  # degrees above the T: the raised hand beside the head, clear of it
# The Wave preset until 2026-12-22 raised the arm to 110°, and the forearm passed 42 mm into the
# head, a pose no body can take (no other training or held-out sequence puts a hand in the head).
# The library still holds it (`hold_wave`), so the models trained on it reproduce.
_FORMER_WAVE_RAISE = 110


def _preset(index: int, former: bool = False) -> Rotations:
    """A viewer preset's joint rotations; `former`: the Wave as `hold_wave` holds it."""
    name = PRESET_NAMES[index]
    if name == "T-pose":
        return {}
    if name == "A-pose":
        return _arms(-45 * _D)
    if name == "Walk":
        return {
            **_arms(-70 * _D, 0, 15 * _D),
            **_leg("left", 25 * _D, 0, 10 * _D - 0.05),
            **_leg("right", -15 * _D, 0, 25 * _D - 0.05),
        }
    if name == "Wave":
        elevation = _FORMER_WAVE_RAISE if former else _WAVE_RAISE
        return {
            **_arm("left", -70 * _D),
            **_arm("right", elevation * _D, 0, 70 * _D),
            "neck": _v(0, -20 * _D),
        }
    return {
        **_arms(-60 * _D, 0, 40 * _D),
        **_leg("left", 90 * _D, 0, 90 * _D - 0.05),
        **_leg("right", 90 * _D, 0, 90 * _D - 0.05),
    }


def _prefixed(table: dict, prefix: str) -> dict:
    return {prefix + k: v for k, v in table.items()}


def _unprefixed(p: Params, prefix: str) -> Params:
    return {k[len(prefix) :]: v for k, v in p.items() if k.startswith(prefix)}


def _combo(first: str, second: str) -> Callable[[np.ndarray, Params], Rotations]:
    """Legs and spine of family `first`, arms and head of family `second` (parameters prefixed a_/b_)."""

    def rotations(phi: np.ndarray, p: Params) -> Rotations:
        a = FAMILIES[first].rotations(phi, _unprefixed(p, "a_"))
        b = FAMILIES[second].rotations(phi, _unprefixed(p, "b_"))
        legs = {k: v for k, v in a.items() if k not in _ARM_JOINTS}
        arms = {k: v for k, v in b.items() if k in _ARM_JOINTS}
        for k, v in b.items():  # the spine of both: a walk with a twist
            if k.startswith("spine"):
                legs[k] = legs.get(k, 0.0) + v
        return {**legs, **arms}

    return rotations


@dataclass(frozen=True)
class Family:
    """A parametric motion: rotations of (phase, params), ranges of its continuous parameters
    (choices: the discrete ones), a hop height and a forward travel per cycle."""

    name: str
    rotations: Callable[[np.ndarray, Params], Rotations]
    ranges: dict[str, tuple[float, float]]
    choices: dict[str, tuple[float, ...]] = field(default_factory=dict)
    hop: Callable[[np.ndarray, Params], np.ndarray] | None = None
    stride: Callable[[Params], float] | None = None


def _run_hop(phi: np.ndarray, p: Params) -> np.ndarray:
    return p["hop"] * np.abs(np.sin(phi))


FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family(
            "walk",
            _gait,
            {
                "hip": (0.2, 0.5),
                "knee": (0.3, 0.8),
                "swing": (0.1, 0.45),
                "elbow": (0.05, 0.5),
                "lean": (0.0, 0.08),
                "arms": (-1.3, -0.9),
            },
            stride=lambda p: 2.6 * p["hip"],
        ),
        Family(
            "run",
            _gait,
            {
                "hip": (0.35, 0.55),
                "knee": (0.8, 1.15),
                "swing": (0.3, 0.55),
                "elbow": (0.7, 1.2),
                "lean": (0.05, 0.12),
                "arms": (-1.3, -1.0),
                "hop": (0.02, 0.05),
            },
            hop=_run_hop,
            stride=lambda p: 3.6 * p["hip"],
        ),
        Family(
            "leg_raise",
            _leg_raise,
            {"height": (0.3, 1.0), "chamber": (0.0, 0.9), "arms": (-1.2, -0.2)},
            {"right": (0.0, 1.0), "direction": (0.0, 1.0, 2.0)},
        ),
        Family("squat", _squat, {"depth": (0.4, 1.0), "arms": (-1.25, 0.0), "forward": (0.0, 1.4)}),
        Family(
            "lunge",
            _lunge,
            {"depth": (0.4, 1.0), "arms": (0.0, 1.2)},
            {"right": (0.0, 1.0), "direction": (0.0, 1.0)},
        ),
        Family(
            "sit",
            _sit,
            {
                "hip": (1.2, 1.7),
                "knee": (1.2, 1.7),
                "lean": (-0.1, 0.25),
                "arms": (-1.25, -0.7),
                "elbow": (0.1, 1.0),
            },
        ),
        Family(
            "torso",
            _torso,
            {
                "bow": (0.0, 0.8),
                "side": (0.0, 0.35),
                "twist": (0.0, 0.45),
                "offset": (0.0, 6.28),
                "arms": (-1.25, 0.0),
                "elbow": (0.0, 1.2),
            },
        ),
        Family(
            "arm_raise",
            _arm_raise,
            {"high": (-0.6, 1.9), "forward": (-0.3, 1.3), "elbow": (0.0, 1.2), "lag": (0.0, 3.14)},
        ),
        Family(
            "wave",
            _wave,
            {"high": (0.9, 1.95), "elbow": (0.5, 1.5), "low": (-1.3, -0.9), "head": (-0.4, 0.4)},
            {"right": (0.0, 1.0)},
        ),
        Family("turn", _turn, {"angle": (-3.1, 3.1), "arms": (-1.2, 0.0), "elbow": (0.0, 0.6)}),
        Family("hold", _hold, {"sway": (0.02, 0.1)}, {"preset": tuple(float(i) for i in range(5))}),
    )
}
# Leg families × arm families combined (train and test use different pairings).
_TRAIN_COMBOS = (
    ("walk", "wave"),
    ("squat", "arm_raise"),
    ("lunge", "torso"),
    ("leg_raise", "arm_raise"),
    ("sit", "wave"),
    ("run", "torso"),
    ("turn", "arm_raise"),
    ("walk", "arm_raise"),
)
_TEST_COMBOS = (("squat", "wave"), ("walk", "torso"), ("leg_raise", "wave"))
for _a, _b in _TRAIN_COMBOS + _TEST_COMBOS:
    FAMILIES[f"{_a}+{_b}"] = Family(
        f"{_a}+{_b}",
        _combo(_a, _b),
        _prefixed(FAMILIES[_a].ranges, "a_") | _prefixed(FAMILIES[_b].ranges, "b_"),
        _prefixed(FAMILIES[_a].choices, "a_") | _prefixed(FAMILIES[_b].choices, "b_"),
        hop=FAMILIES[_a].hop and (lambda phi, p, h=FAMILIES[_a].hop: h(phi, _unprefixed(p, "a_"))),
        stride=FAMILIES[_a].stride and (lambda p, s=FAMILIES[_a].stride: s(_unprefixed(p, "a_"))),
    )


@dataclass(frozen=True)
class Twist:
    """A rotation about a limb's own length, which the families leave at 0: `offset +
    amplitude·sin(φ + phase)` on component `axis` of `joint`'s axis-angle."""

    joint: str
    axis: int
    offset: float
    amplitude: float
    phase: float


# The limb twists a twisted sequence draws (joint, axis: the bone's direction in the T-pose) and
# the largest |offset| and amplitude of each: upper arms and forearms about x, thighs about y,
# hands about x and z (flexion); every sum stays within the joint limits.
TWIST_REACH = {
    ("left_shoulder", 0): 0.5,
    ("right_shoulder", 0): 0.5,
    ("left_elbow", 0): 0.15,
    ("right_elbow", 0): 0.15,
    ("left_wrist", 0): 0.3,
    ("right_wrist", 0): 0.3,
    ("left_wrist", 2): 0.3,
    ("right_wrist", 2): 0.3,
    ("left_hip", 1): 0.3,
    ("right_hip", 1): 0.3,
}
TWISTED_DRAWS = 3  # twisted training sequences per family


@dataclass(frozen=True)
class MotionSpec:
    """One sequence: a family with fixed parameters, sampled at `frames` phases over `cycles`
    cycles from `phase`, the body turned by `yaw` about the vertical, and limb `twists` added."""

    name: str
    family: str
    params: Params
    frames: int
    cycles: float = 1.0
    phase: float = 0.0
    yaw: float = 0.0
    twists: tuple[Twist, ...] = ()


def _draw(family: Family, rng: np.random.Generator) -> Params:
    params = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in family.ranges.items()}
    return params | {k: float(rng.choice(options)) for k, options in family.choices.items()}


def _drawn(
    name: str, family: str, rng: np.random.Generator, frames: int, speeds: tuple[float, ...], turn: float
) -> MotionSpec:
    """A sequence of `family` with drawn parameters, speed (cycles), phase and body turn (±`turn`)."""
    params = _draw(FAMILIES[family], rng)
    cycles = float(rng.choice(speeds))
    return MotionSpec(
        name,
        family,
        params,
        frames,
        cycles,
        float(rng.uniform(0, 2 * np.pi)),
        float(rng.uniform(-turn, turn)),
    )


def _twisted(spec: MotionSpec, rng: np.random.Generator) -> MotionSpec:
    """`spec` with every limb twist of TWIST_REACH drawn: offset and amplitude up to the reach each."""
    twists = tuple(
        Twist(
            joint,
            axis,
            float(rng.uniform(-reach, reach)),
            float(rng.uniform(0, reach)),
            float(rng.uniform(0, 2 * np.pi)),
        )
        for (joint, axis), reach in TWIST_REACH.items()
    )
    return replace(spec, twists=twists)


def _held(k: int, clear: bool = False) -> MotionSpec:
    """The hold of viewer preset k (12 frames, its own sway); `clear`: the Wave as it is now."""
    params = {"sway": 0.03 + 0.015 * k, "preset": float(k)} | ({"clear": 1.0} if clear else {})
    return MotionSpec(
        f"hold_{PRESET_NAMES[k].lower()}" + ("_clear" if clear else ""), "hold", params, frames=12
    )


def _library() -> tuple[dict[str, MotionSpec], tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    specs: list[MotionSpec] = []
    rng = np.random.default_rng(20261215)
    train_counts = {
        "walk": 5,
        "run": 4,
        "leg_raise": 8,
        "squat": 3,
        "lunge": 4,
        "sit": 3,
        "torso": 5,
        "arm_raise": 6,
        "wave": 3,
        "turn": 3,
    }
    for name, count in train_counts.items():
        specs += [_drawn(f"{name}_{k:02d}", name, rng, 20, (1.0, 1.5, 2.0), 0.5) for k in range(count)]
    specs += [_drawn(f"{a}+{b}_00", f"{a}+{b}", rng, 20, (1.0,), 0.5) for a, b in _TRAIN_COMBOS]
    specs += [_held(k) for k in range(len(PRESET_NAMES))]
    # Twisted sequences: three more draws of each family with the limbs turned about their length
    # (upper arms, forearms, hands, thighs), as people hold them and the families above never do.
    rng = np.random.default_rng(20261220)
    for k in range(TWISTED_DRAWS):  # draw k of every family before draw k + 1: the library only grows
        for name in train_counts:
            specs.append(_twisted(_drawn(f"{name}_twist_{k:02d}", name, rng, 20, (1.0, 1.5, 2.0), 0.5), rng))
    # The Wave preset as it is now, held last so that every earlier frame keeps its place (the
    # shape set deals the library's frames to its bodies in turn).
    specs.append(_held(PRESET_NAMES.index("Wave"), clear=True))
    train = tuple(s.name for s in specs)
    # Held-out sequences: new draws (amplitudes), speeds, phases, turns and pairings.
    rng = np.random.default_rng(777)
    test_families = (
        "walk",
        "run",
        "leg_raise",
        "squat",
        "lunge",
        "sit",
        "torso",
        "arm_raise",
        "wave",
        "turn",
    )
    for name in test_families + tuple(f"{a}+{b}" for a, b in _TEST_COMBOS):
        specs.append(_drawn(f"test_{name}", name, rng, 8, (0.75, 1.25), 0.8))
    rng = np.random.default_rng(778)
    for name in ("walk", "sit", "arm_raise", "squat+wave"):
        specs.append(_twisted(_drawn(f"test_{name}_twist", name, rng, 8, (0.75, 1.25), 0.8), rng))
    test = tuple(s.name for s in specs if s.name not in train)
    # Out of distribution: the former library's run and kick, beyond every training range.
    run = {"hip": 0.6, "knee": 1.4, "swing": 0.6, "elbow": 1.4, "lean": 0.12, "arms": -1.25, "hop": 0.06}
    kick = {"height": 1.3, "chamber": 1.2, "arms": -0.75, "right": 1.0, "direction": 0.0}
    specs += [MotionSpec("run", "run", run, frames=12), MotionSpec("kick", "leg_raise", kick, frames=12)]
    ood = ("run", "kick")
    return {s.name: s for s in specs}, train, test, ood


MOTIONS, TRAIN_MOTIONS, TEST_MOTIONS, OOD_MOTIONS = _library()

# Training sequences whose poses push one body part into another, deeper than the rest pose's own
# overlap (the thighs, 20 mm), at their worst frame (`scripts/self_penetration.py --every 1`): the
# former Wave's forearm 59 mm into the head, the two forearms 40 mm into each other, the right hand
# 38 mm into the right thigh. No body takes these poses; their scans are unions of overlapping parts.
INTERPENETRATING = ("hold_wave", "turn+arm_raise_00", "run_twist_00")


def preset_pose(name: str) -> np.ndarray:
    """The SMPL pose (72,) of a viewer preset (one of PRESET_NAMES)."""
    pose = np.zeros((24, 3))
    for joint, rotvec in _preset(PRESET_NAMES.index(name)).items():
        pose[_J[joint]] = rotvec
    return pose.reshape(72)


def motion_poses(name: str, n_frames: int | None = None) -> np.ndarray:
    """Poses (n_frames, 72) of sequence `name` (its own frame count by default), clipped to the
    joint limits."""
    if name not in MOTIONS:
        raise KeyError(f"unknown motion {name!r}; known: {', '.join(MOTIONS)}")
    spec = MOTIONS[name]
    phi = _phases(spec, n_frames)
    poses = np.zeros((len(phi), 24, 3))
    for joint, rotvec in FAMILIES[spec.family].rotations(phi, spec.params).items():
        poses[:, _J[joint]] += np.broadcast_to(rotvec, (len(phi), 3))
    for t in spec.twists:
        poses[:, _J[t.joint], t.axis] += t.offset + t.amplitude * np.sin(phi + t.phase)
    poses[:, 0, 1] += spec.yaw
    poses = np.clip(poses, JOINT_LIMITS[..., 0], JOINT_LIMITS[..., 1])
    return poses.reshape(len(phi), 72)


def _phases(spec: MotionSpec, n_frames: int | None) -> np.ndarray:
    n = spec.frames if n_frames is None else n_frames
    return spec.phase + np.arange(n) * (2 * np.pi * spec.cycles / n)


def motion_frames(
    name: str, skeleton: SkeletonData, betas: np.ndarray | None = None, n_frames: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Poses (N, 72) and translations (N, 3): the sequence placed on the floor, moving forward."""
    poses = motion_poses(name, n_frames)
    spec = MOTIONS[name]
    family = FAMILIES[spec.family]
    n = len(poses)
    b = torch.zeros(n, NUM_BETAS, dtype=torch.float64)
    if betas is not None:
        b[:] = torch.as_tensor(betas, dtype=torch.float64)
    fk = Skeleton(skeleton, torch.float64)
    zero = torch.zeros(n, 3, dtype=torch.float64)
    joints, _ = fk(torch.as_tensor(poses), b, zero)
    rest, _ = fk(torch.zeros(1, 72, dtype=torch.float64), b[:1], zero[:1])
    floor = rest[0, _FOOT_JOINTS, 1].min().item()
    lowest = joints[:, _FOOT_JOINTS, 1].min(1).values.numpy()
    phi = _phases(spec, n_frames)
    trans = np.zeros((n, 3))
    trans[:, 1] = floor - lowest + (family.hop(phi, spec.params) if family.hop else 0.0)
    travel = (family.stride(spec.params) if family.stride else 0.0) * (phi - spec.phase) / (2 * np.pi)
    trans[:, 0] = travel * np.sin(spec.yaw)
    trans[:, 2] = travel * np.cos(spec.yaw)
    return poses, trans
