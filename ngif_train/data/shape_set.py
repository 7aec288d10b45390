"""A shape set: one subject directory per body shape, for a multi-shape model (paper §3.4).

    SET/shapes.json     {"format": "ngif-shape-set", "garment": …, "shapes": [{"name", "role", "betas"}]}
    SET/NAME/           one subject directory per shape (docs/data.md)

Roles: `train` shapes span β1…β3 at ±2σ (the mean shape, ±2 on each, four corners) and share out
the frames of the library's training motions between them (frame j to shape j mod 11, so every
shape sees every motion, at its own phases, and the set holds the library's ~1700 training frames
once); `test` shapes lie inside that range and `beyond` shapes at ±3σ, outside it; both hold only
the held-out motions (TEST_MOTIONS) and no training samples.
"""

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ngif_serve.engine.atomic import atomic_write_text
from ngif_train.body.smpl_tree import NUM_BETAS
from ngif_train.errors import DataError
from ngif_train.synth.motions import TEST_MOTIONS, TRAIN_MOTIONS
from ngif_train.synth.scan import COAT

FORMAT = "ngif-shape-set"
MANIFEST = "shapes.json"
ROLES = ("train", "test", "beyond")
TRAIN_SIGMA = 2.0  # training shapes reach ±this on β1…β3
BEYOND_SIGMA = 3.0
# (β1, β2, β3) of each shape; the other components are 0
_PLAN = {
    "train": [
        (0, 0, 0),
        *[tuple(s * TRAIN_SIGMA * (k == i) for k in range(3)) for i in range(3) for s in (1, -1)],
        (2, 2, 2),
        (-2, -2, -2),
        (2, -2, 2),
        (-2, 2, -2),
    ],
    "test": [(1, 1, -1), (-1, -1, 1), (-1.5, 0.5, 1.5)],
    "beyond": [tuple(s * BEYOND_SIGMA * (k == i) for k in range(3)) for i in range(3) for s in (1, -1)],
}


@dataclass(frozen=True)
class Shape:
    """One body shape of the set: its subject directory's name, role and betas (10,)."""

    name: str
    role: str
    betas: tuple[float, ...]


def shape_name(betas: tuple[float, ...]) -> str:
    """`b0` for the mean shape, else its non-zero components, e.g. `b1+2_b3-1.5`."""
    parts = [f"b{i + 1}{b:+g}" for i, b in enumerate(betas) if b]
    return "_".join(parts) or "b0"


def default_shapes() -> tuple[Shape, ...]:
    """The issue's set: 11 training shapes, 3 inside their range, 6 beyond it at ±3σ."""
    out = []
    for role, rows in _PLAN.items():
        for row in rows:
            # + 0.0 turns the plan's −0.0 (−1 · 2 · False) into 0.0 for the manifest
            betas = tuple(float(b) + 0.0 for b in row) + (0.0,) * (NUM_BETAS - 3)
            out.append(Shape(shape_name(betas), role, betas))
    return tuple(out)


@dataclass(frozen=True)
class ShapeFrames:
    """The library frames one shape of the set holds: its motions, and its `share` (k, n) of their
    frames (`synthesize.frame_params`; None: every frame)."""

    motions: tuple[str, ...]
    share: tuple[int, int] | None


def shape_frames(shapes: tuple[Shape, ...]) -> dict[str, ShapeFrames]:
    """Frames per shape: the training motions' frames dealt round-robin to the training shapes,
    the held-out motions, every frame, to every test and beyond shape."""
    train = [s.name for s in shapes if s.role == "train"]
    dealt = {name: ShapeFrames(TRAIN_MOTIONS, (i, len(train))) for i, name in enumerate(train)}
    return {s.name: dealt[s.name] if s.role == "train" else ShapeFrames(TEST_MOTIONS, None) for s in shapes}


def write_manifest(root: Path, shapes: tuple[Shape, ...], garment: str) -> None:
    """Write SET/shapes.json."""
    rows = [{"name": s.name, "role": s.role, "betas": list(s.betas)} for s in shapes]
    text = json.dumps({"format": FORMAT, "garment": garment, "shapes": rows}, indent=1)
    atomic_write_text(root / MANIFEST, text + "\n")


def read_manifest(path: Path) -> tuple[Shape, ...]:
    """The shapes of a manifest file (or of SET/shapes.json for a directory); DataError otherwise."""
    path = path / MANIFEST if path.is_dir() else path
    try:
        raw = json.loads(path.read_text())
        if raw.get("format") != FORMAT:
            raise ValueError(f"format is not {FORMAT!r}")
        shapes = tuple(
            Shape(str(r["name"]), str(r["role"]), tuple(map(float, r["betas"]))) for r in raw["shapes"]
        )
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise DataError(f"{path}: not a shape-set manifest ({exc})") from exc
    names = [s.name for s in shapes]
    bad = [
        s.name
        for s in shapes
        if s.role not in ROLES
        or len(s.betas) != NUM_BETAS
        or Path(s.name).name != s.name
        or names.count(s.name) > 1
    ]
    if bad or not shapes:
        raise DataError(f"{path}: bad shape entries {', '.join(bad) or '(none listed)'}")
    return shapes


def training_dirs(paths: list[Path]) -> tuple[Path, ...]:
    """Subject directories to train on: each path is a subject directory, or a shape set (its
    directory or manifest file) standing for its training shapes."""
    out: list[Path] = []
    for path in paths:
        manifest = path / MANIFEST if (path / MANIFEST).is_file() else path
        if manifest.suffix == ".json":
            out += [manifest.parent / s.name for s in read_manifest(manifest) if s.role == "train"]
        else:
            out.append(path)
    return tuple(out)


@dataclass(frozen=True)
class BuildReport:
    """What a shape-set build did."""

    shapes: int
    train_frames: int
    test_frames: int
    seconds: float


def build_shape_set(
    root: Path,
    shapes: tuple[Shape, ...],
    *,
    garment: str,
    frames: int | None = None,
    test_frames: int = 4,
    coat: float = COAT,
    workers: int = 2,
    progress: bool = True,
) -> BuildReport:
    """Synthesise every shape's subject under `root` (training shapes also prepared; scans coated
    `coat` metres), then write the manifest; frames per motion: each motion's own count (or
    `frames`) to train, `test_frames` held out. A rerun completes what is missing."""
    from ngif_train.data.prepare import prepare_subject
    from ngif_train.data.synthesize import synthesize_subject

    start = time.perf_counter()
    counts = {"train": 0, "test": 0}
    plan = shape_frames(shapes)
    for shape in shapes:
        train = shape.role == "train"
        report = synthesize_subject(
            root / shape.name,
            motions=plan[shape.name].motions,
            share=plan[shape.name].share,
            frames_per_motion=frames if train else test_frames,
            garment=garment,
            betas=np.asarray(shape.betas),
            coat=coat,
            workers=workers,
            progress=progress,
        )
        if train:
            prepare_subject(root / shape.name, workers=workers, progress=progress)
        counts["train" if train else "test"] += report.frames
    write_manifest(root, shapes, garment)
    return BuildReport(len(shapes), counts["train"], counts["test"], time.perf_counter() - start)
