"""Ray Data: the frames of many motion files meshed across a cluster's workers, one onnxruntime
session set per actor, then one GLB per motion written atomically: the bytes ``ngif-animate`` writes.

``python -m ngif_ray.batch MOTION… --out-dir DIR [--model M] [--resolution R] [--workers N]
[--every K] [--frames A:B] [--up y|z]`` (the last three as ``ngif-animate``'s)
"""

from __future__ import annotations

import math
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import ray

from ngif_serve.animate_cli import add_motion_options
from ngif_serve.api.settings import Settings, default_model_path
from ngif_serve.cli import OneLineErrorParser, bounded_type
from ngif_serve.engine.atomic import atomic_write_bytes
from ngif_serve.engine.limits import MAX_RESOLUTION, MIN_RESOLUTION
from ngif_serve.engine.meshing import Mesh
from ngif_serve.engine.model_file import ModelError
from ngif_serve.engine.motion import Motion, MotionError, UpAxis
from ngif_serve.engine.motion_file import load_motion
from ngif_serve.engine.pipeline import Meshing, Surface
from ngif_serve.engine.runtime import Body, load_runtime
from ngif_serve.engine.sequence import DEFAULT_RESOLUTION, frame_surface, motion_glb
from ngif_serve.engine.timing import Deadline
from ngif_serve.engine.up_axis import in_model_frame


class FrameMesher:
    """A Ray Data actor on one core: loads the model once, then meshes batches of frame rows
    (``motion``, ``frame``, ``pose`` [72], ``betas`` [10], ``trans`` [3]) into
    ``vertices``, ``normals`` and ``faces``."""

    def __init__(self, model: str, resolution: int) -> None:
        self.runtime = load_runtime(Path(model), 1, Settings().chunk_points)
        self.meshing = Meshing(resolution)

    def __call__(self, batch: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        surfaces = [
            frame_surface(self.meshing, self.runtime, Body(pose, betas, trans), Deadline(math.inf))
            for pose, betas, trans in zip(batch["pose"], batch["betas"], batch["trans"], strict=True)
        ]

        def column(values: list[np.ndarray]) -> np.ndarray:
            out = np.empty(len(values), dtype=object)
            out[:] = values
            return out

        return {
            "motion": batch["motion"],
            "frame": batch["frame"],
            "vertices": column([s.mesh.vertices for s in surfaces]),
            "normals": column([s.normals for s in surfaces]),
            "faces": column([s.mesh.faces for s in surfaces]),
        }


@dataclass(frozen=True)
class BatchJob:
    """Motion files to animate, into ``out_dir`` (one ``NAME.glb`` per ``NAME.npz|json``); ``frames``,
    ``every`` and ``up`` as ``load_motion`` takes them, for every file."""

    motions: list[Path]
    out_dir: Path
    model: Path
    resolution: int = DEFAULT_RESOLUTION
    workers: int = 1
    every: int = 1
    frames: tuple[int, int | None] = (0, None)
    up: UpAxis | None = None

    def outputs(self) -> list[Path]:
        return [self.out_dir / f"{path.stem}.glb" for path in self.motions]


def _frame_rows(motions: dict[str, Motion], default_betas: list[float]) -> list[dict[str, object]]:
    rows = []
    for name, motion in motions.items():
        for i in range(len(motion)):
            body = motion.body(i, default_betas)
            rows.append(
                {"motion": name, "frame": i, "pose": body.pose, "betas": body.betas, "trans": body.transl}
            )
    return rows


def run_batch(job: BatchJob) -> list[Path]:
    """Mesh every frame of ``job`` on Ray (``ray.init`` first, or it starts a local instance) and
    write the GLBs; returns their paths. ``MotionError`` / ``ModelError`` before any work."""
    stems = [path.stem for path in job.motions]
    if len(set(stems)) != len(stems):
        raise MotionError("two motion files have the same name; their GLBs would collide")
    runtime = load_runtime(job.model, 1, Settings().chunk_points)  # the rest pelvis of z-up motions
    info = runtime.info
    motions = {
        str(path): in_model_frame(load_motion(path, job.frames, job.every, job.up), runtime)
        for path in job.motions
    }
    frames = ray.data.from_items(
        _frame_rows(motions, info.default_betas), override_num_blocks=job.workers * 4
    )
    meshed = frames.map_batches(
        FrameMesher,
        fn_constructor_kwargs={"model": str(job.model), "resolution": job.resolution},
        batch_size=1,
        batch_format="numpy",
        compute=ray.data.ActorPoolStrategy(size=job.workers),
        num_cpus=1,
    )
    surfaces: dict[str, dict[int, Surface]] = defaultdict(dict)
    for row in meshed.iter_rows():
        mesh = Mesh(np.asarray(row["vertices"], np.float32), np.asarray(row["faces"], np.uint32))
        surfaces[row["motion"]][int(row["frame"])] = Surface(mesh, np.asarray(row["normals"], np.float32), 0)
    for path, out in zip(job.motions, job.outputs(), strict=True):
        motion = motions[str(path)]
        frames_in_order = [surfaces[str(path)][i] for i in range(len(motion))]
        atomic_write_bytes(out, motion_glb(frames_in_order, motion.fps, info.version, job.resolution))
    return job.outputs()


def main(argv: list[str] | None = None) -> int:
    parser = OneLineErrorParser(
        prog="ngif-ray-batch", description="Animate many motions on Ray (docs/motions.md)."
    )
    parser.add_argument("motions", type=Path, nargs="+", help="AMASS-style .npz or JSON motions")
    parser.add_argument("--out-dir", type=Path, required=True, help="where NAME.glb are written")
    parser.add_argument("--model", type=Path, default=default_model_path(), help="ONNX model file")
    parser.add_argument(
        "--resolution", type=bounded_type(int, MIN_RESOLUTION, MAX_RESOLUTION), default=DEFAULT_RESOLUTION
    )
    parser.add_argument("--workers", type=bounded_type(int, 1, None), default=1, help="meshing actors")
    add_motion_options(parser)
    args = parser.parse_args(argv)
    job = BatchJob(
        args.motions,
        args.out_dir,
        args.model,
        args.resolution,
        args.workers,
        every=args.every,
        frames=args.frames,
        up=args.up,
    )
    try:
        for path in run_batch(job):
            print(path)
    except (MotionError, ModelError) as exc:
        print(f"ngif-ray-batch: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
