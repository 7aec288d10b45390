"""``ngif-animate``: a motion file (AMASS ``.npz`` or a JSON pose list) → one animated GLB, atomically."""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import fields
from pathlib import Path

from tqdm import tqdm

from ngif_serve.api.settings import Settings, default_model_path
from ngif_serve.cli import OneLineErrorParser, add_setting, bounded_type
from ngif_serve.engine.atomic import atomic_write_bytes
from ngif_serve.engine.backends import BackendError
from ngif_serve.engine.cores import available_cores
from ngif_serve.engine.limits import MAX_RESOLUTION, MIN_RESOLUTION
from ngif_serve.engine.meshing import EmptySurfaceError, MeshTooLargeError
from ngif_serve.engine.model_file import ModelError
from ngif_serve.engine.motion import UP_AXES, Motion, MotionError, frame_range
from ngif_serve.engine.motion_file import load_motion
from ngif_serve.engine.pipeline import Meshing
from ngif_serve.engine.runtime import load_runtime
from ngif_serve.engine.sequence import DEFAULT_RESOLUTION, mesh_frames, motion_glb
from ngif_serve.engine.timing import Deadline

PROG = "ngif-animate"


def _frames(text: str) -> tuple[int, int | None]:
    try:
        return frame_range(text)
    except MotionError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_motion_options(parser: argparse.ArgumentParser) -> None:
    """``--every``, ``--frames`` and ``--up``: which frames of a motion file, and its up axis
    (``ngif-animate`` and ``ngif_ray.batch``; the arguments of ``load_motion``)."""
    parser.add_argument("--every", type=bounded_type(int, 1, None), default=1, help="keep every K-th frame")
    parser.add_argument("--frames", type=_frames, default=(0, None), help="frames A:B (B excluded)")
    parser.add_argument(
        "--up",
        choices=UP_AXES,
        default=None,
        help="the motion's up axis (default: z for an .npz, as AMASS; for JSON its 'up' key, else y)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(
        prog=PROG,
        description="Mesh every frame of a motion with an ngif model into one animated GLB "
        "(one mesh per frame, shown for its time step; docs/motions.md).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument(
        "motion", type=Path, help="AMASS-style .npz (SMPL, SMPL-H or SMPL-X) or a JSON motion"
    )
    parser.add_argument("out", type=Path, help="the .glb to write (atomically)")
    parser.add_argument("--model", type=Path, default=default_model_path(), help="ONNX model file")
    parser.add_argument(
        "--resolution",
        type=bounded_type(int, MIN_RESOLUTION, MAX_RESOLUTION),
        default=DEFAULT_RESOLUTION,
        help="grid cells along the longest side of each frame's body box",
    )
    add_motion_options(parser)
    parser.add_argument(
        "--threads",
        type=bounded_type(int, 1, None),
        default=available_cores(),
        help="network calls side by side",
    )
    add_setting(parser, next(f for f in fields(Settings) if f.name == "device"))
    return parser


def animate_file(args: argparse.Namespace) -> tuple[Motion, int]:
    """Write the GLB of ``args.motion``; returns the motion animated and the GLB's size in bytes."""
    motion = load_motion(args.motion, args.frames, args.every, args.up)
    runtime = load_runtime(args.model, args.threads, Settings().chunk_points, backend=args.device)
    with tqdm(total=len(motion), unit="frame", desc=args.motion.name, file=sys.stderr) as bar:
        frames = mesh_frames(
            Meshing(args.resolution), runtime, motion, Deadline(math.inf), lambda _: bar.update()
        )
    glb = motion_glb(frames, motion.fps, runtime.info.version, args.resolution)
    atomic_write_bytes(args.out, glb)
    return motion, len(glb)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        motion, size = animate_file(args)
    except (MotionError, ModelError, BackendError, EmptySurfaceError, MeshTooLargeError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"{PROG}: error: cannot write {args.out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    per_frame = size / len(motion) / 1024
    print(f"{args.out}: {len(motion)} frames at {motion.fps:g} fps, {per_frame:.0f} KiB per frame")
    return 0
