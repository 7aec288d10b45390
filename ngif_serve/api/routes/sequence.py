"""``POST /animate/sequence``: a motion (JSON pose list or AMASS ``.npz``) in, one animated GLB out."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, Response

from ngif_serve.api.admitted import resolution_cost, run_admitted
from ngif_serve.api.errors import ApiError
from ngif_serve.api.request_body import read_body
from ngif_serve.api.routes.animate import ERROR_SCHEMA, check_resolution, outside_training
from ngif_serve.api.state import AppState
from ngif_serve.engine.glb import MEDIA_TYPE
from ngif_serve.engine.limits import MAX_RESOLUTION, MIN_RESOLUTION
from ngif_serve.engine.motion import MAX_FPS, UP_AXES, Motion, MotionError, UpAxis, frame_range
from ngif_serve.engine.motion_file import read_motion
from ngif_serve.engine.pipeline import Meshing
from ngif_serve.engine.runtime import ModelRuntime
from ngif_serve.engine.sequence import DEFAULT_RESOLUTION, mesh_frames, motion_glb
from ngif_serve.engine.timing import Deadline, StageTimer

_ERRORS = {
    408: "Body not received within --body-timeout-s (`body_timeout`).",
    413: "Body larger than --max-sequence-bytes (`body_too_large`), or more frames than --max-frames "
    "(`too_many_frames`).",
    422: "Not a motion (`invalid_motion`: wrong shapes, NaN, unknown pose layout, no frame rate, …), "
    "invalid query values (`invalid_request`), resolution above the cap (`resolution_too_high`), a "
    "frame without surface (`empty_surface`) or over --max-faces (`mesh_too_large`).",
    503: "Model not ready (`not_ready`), or the motion's frames would not be done by the deadline "
    "with the work ahead (`overloaded`); see `Retry-After`.",
    504: "Past --deadline-s (`deadline_exceeded`), queued or running.",
}
_JSON_MOTION = {
    "type": "object",
    "required": ["fps", "poses"],
    "additionalProperties": False,
    "properties": {
        "fps": {"type": "number", "exclusiveMinimum": 0, "maximum": MAX_FPS},
        "poses": {
            "type": "array",
            "minItems": 1,
            "items": {"type": "array", "minItems": 72, "maxItems": 72, "items": {"type": "number"}},
        },
        "trans": {
            "type": "array",
            "items": {"type": "array", "minItems": 3, "maxItems": 3, "items": {"type": "number"}},
        },
        "betas": {"type": "array", "maxItems": 10, "items": {"type": "number"}},
        "up": {"type": "string", "enum": list(UP_AXES), "default": "y"},
    },
}
_OPENAPI: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {"schema": _JSON_MOTION},
            "application/octet-stream": {
                "schema": {"type": "string", "format": "binary"},
                "description": "An AMASS-style .npz (docs/motions.md).",
            },
        },
    },
    "responses": {
        "200": {
            "description": "One mesh per frame, each shown for its time step.",
            "content": {MEDIA_TYPE: {"schema": {"type": "string", "format": "binary"}}},
        },
        **{str(code): {"description": t, "content": ERROR_SCHEMA} for code, t in _ERRORS.items()},
    },
}


def _motion(body: bytes, frames: str, every: int, up: UpAxis | None, max_frames: int) -> Motion:
    try:
        motion = read_motion(body, up).selected(*frame_range(frames), every)
    except MotionError as exc:
        raise ApiError(422, "invalid_motion", str(exc)) from None
    if len(motion) > max_frames:
        message = f"{len(motion)} frames, over this server's cap of {max_frames} (--max-frames)"
        raise ApiError(413, "too_many_frames", message)
    return motion


async def sequence_endpoint(
    request: Request,
    state: AppState,
    resolution: Annotated[
        int | None, Query(ge=MIN_RESOLUTION, le=MAX_RESOLUTION, description="grid cells per frame")
    ] = None,
    every: Annotated[int, Query(ge=1, le=1000, description="keep every K-th frame")] = 1,
    frames: Annotated[str, Query(max_length=24, description="frames A:B (B excluded)")] = ":",
    up: Annotated[
        UpAxis | None,
        Query(description="the motion's up axis (default: z for an .npz, for JSON its 'up' key, else y)"),
    ] = None,
) -> Response:
    """Mesh every frame of a motion and return them as one animated GLB."""
    settings = state.settings
    body = await read_body(request, settings.max_sequence_bytes, settings.body_timeout_s)
    grid = resolution or min(DEFAULT_RESOLUTION, settings.max_resolution)
    check_resolution(grid, settings.max_resolution)
    motion = _motion(body, frames, every, up, settings.max_frames)
    meshing = Meshing(grid, settings.band_lipschitz, settings.fine_band_lipschitz, settings.max_faces)

    def work(runtime: ModelRuntime, deadline: Deadline, timer: StageTimer) -> bytes:
        with timer.stage("frames"):
            surfaces = mesh_frames(meshing, runtime, motion, deadline)
        with timer.stage("glb"):
            return motion_glb(surfaces, motion.fps, runtime.info.version, grid)

    glb, timer = await run_admitted(request, state, len(motion) * resolution_cost(grid), work)
    headers = {
        "Server-Timing": timer.server_timing(),
        "X-Ngif-Frames": str(len(motion)),
        "X-Ngif-Fps": f"{motion.fps:g}",
        **outside_training(state, motion.betas),
    }
    return Response(glb, media_type=MEDIA_TYPE, headers=headers)


router = APIRouter()
router.add_api_route(
    "/animate/sequence",
    sequence_endpoint,
    methods=["POST"],
    openapi_extra=_OPENAPI,
    response_class=Response,
)
