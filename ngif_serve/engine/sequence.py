"""A motion meshed frame by frame (network normals) into one animated GLB: the CLI, the server's
``POST /animate/sequence`` and the Ray pipeline all go through ``frame_surface`` and ``motion_glb``."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from ngif_serve.engine.animated_glb import encode_animated_glb
from ngif_serve.engine.meshing import EmptySurfaceError, MeshTooLargeError
from ngif_serve.engine.motion import Motion
from ngif_serve.engine.pipeline import Meshing, Surface
from ngif_serve.engine.runtime import Body, ModelRuntime
from ngif_serve.engine.timing import Deadline, StageTimer
from ngif_serve.engine.up_axis import in_model_frame

DEFAULT_RESOLUTION = 128  # a motion's many meshes: a quarter of the queries of /animate's 256


def _no_progress(frame: int) -> None:
    """The default ``done`` of ``mesh_frames``."""


def frame_surface(meshing: Meshing, runtime: ModelRuntime, body: Body, deadline: Deadline) -> Surface:
    """One frame's surface with network normals; the errors of ``Meshing.surface``."""
    surface, _ = meshing.surface(runtime, body, "network", deadline, StageTimer())
    return surface


def mesh_frames(
    meshing: Meshing,
    runtime: ModelRuntime,
    motion: Motion,
    deadline: Deadline,
    done: Callable[[int], None] = _no_progress,
) -> list[Surface]:
    """Every frame's surface in order (a z-up motion turned y-up first), ``done(i)`` after frame
    ``i``; the errors of ``Meshing.surface``, naming the frame."""
    motion = in_model_frame(motion, runtime)
    surfaces = []
    for i in range(len(motion)):
        try:
            surfaces.append(
                frame_surface(meshing, runtime, motion.body(i, runtime.info.default_betas), deadline)
            )
        except (EmptySurfaceError, MeshTooLargeError) as exc:
            raise type(exc)(f"frame {i}: {exc}") from None
        done(i)
    return surfaces


def motion_glb(frames: Sequence[Surface], fps: float, version: str, resolution: int) -> bytes:
    """The animated GLB of ``frames``, with the model version and the settings in its extras."""
    extras = {
        "ngif.version": version,
        "resolution": resolution,
        "normals": "network",
        "frames": len(frames),
        "fps": fps,
    }
    return encode_animated_glb(frames, fps, extras)
