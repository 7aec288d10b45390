"""``POST /animate``: JSON pose in, GLB out."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from fastapi import APIRouter, Request, Response
from pydantic import ValidationError

from ngif_serve.api.admitted import resolution_cost, run_admitted
from ngif_serve.api.errors import ApiError, invalid_body
from ngif_serve.api.request_body import read_body
from ngif_serve.api.schemas import AnimateRequest, request_schema
from ngif_serve.api.state import AppState
from ngif_serve.engine.glb import MEDIA_TYPE
from ngif_serve.engine.pipeline import Animation, animate
from ngif_serve.engine.runtime import Body, ModelRuntime
from ngif_serve.engine.timing import Deadline, StageTimer

_ERRORS = {
    400: "Body is not JSON (`invalid_json`). A request that is not HTTP/1.1 (a malformed request line "
    "or header) never reaches the app: the HTTP layer answers 400 in text/plain.",
    408: "Body not received within --body-timeout-s (`body_timeout`); the connection is closed.",
    413: "Body larger than --max-body-bytes.",
    422: "Invalid values (code `invalid_request`), resolution above the cap (`resolution_too_high`), "
    "no surface for this pose (`empty_surface`), or a mesh over --max-faces (`mesh_too_large`).",
    503: "Model not ready (`not_ready`) or all slots and the queue busy (`overloaded`); see `Retry-After`.",
    504: "Past --deadline-s (`deadline_exceeded`), queued or running.",
}
ERROR_SCHEMA = {
    "application/json": {"schema": {"type": "object", "properties": {"error": {"type": "object"}}}}
}


def _openapi(max_resolution: int) -> dict[str, Any]:
    return {
        "requestBody": {
            "required": True,
            "content": {"application/json": {"schema": request_schema(max_resolution)}},
        },
        "responses": {
            "200": {
                "description": "The posed mesh.",
                "content": {MEDIA_TYPE: {"schema": {"type": "string", "format": "binary"}}},
            },
            **{str(code): {"description": t, "content": ERROR_SCHEMA} for code, t in _ERRORS.items()},
        },
    }


def _parse(body: bytes, max_resolution: int) -> AnimateRequest:
    try:
        req = AnimateRequest.model_validate_json(body)
    except ValidationError as exc:
        raise invalid_body(exc) from None
    req = req.capped(max_resolution)
    check_resolution(req.resolution, max_resolution)
    return req


def check_resolution(resolution: int, max_resolution: int) -> None:
    """422 ``resolution_too_high`` above this server's cap."""
    if resolution > max_resolution:
        detail = [
            {
                "loc": "resolution",
                "type": "less_than_equal",
                "msg": f"this server allows at most {max_resolution}",
            }
        ]
        raise ApiError(422, "resolution_too_high", "resolution above the server's cap", detail)


def outside_training(state: AppState, betas: Sequence[float] | None) -> dict[str, str]:
    """``X-Ngif-Betas-Outside-Training``: the components of a request's ``betas`` (None: it has none,
    so the subject's) beyond the model's training range; none when all lie inside or it is unknown."""
    assert state.runtime is not None  # called once the work has run
    outside = [] if betas is None else state.runtime.info.betas_outside_training(betas)
    return {"X-Ngif-Betas-Outside-Training": ",".join(map(str, outside))} if outside else {}


def _headers(result: Animation, timer: StageTimer) -> dict[str, str]:
    return {
        "Server-Timing": timer.server_timing(),
        "X-Ngif-Queries": str(result.grid_queries + result.normal_queries),
        "X-Ngif-Queries-Grid": str(result.grid_queries),
        "X-Ngif-Queries-Normals": str(result.normal_queries),
        "X-Ngif-Queries-Dense": str(result.dense_queries),
        "X-Ngif-Vertices": str(len(result.mesh.vertices)),
        "X-Ngif-Faces": str(len(result.mesh.faces)),
        "X-Ngif-Normals": result.normals,
    }


async def animate_endpoint(request: Request, state: AppState) -> Response:
    """Animate the model for a pose and return the mesh as GLB."""
    settings = state.settings
    body = await read_body(request, settings.max_body_bytes, settings.body_timeout_s)
    req = _parse(body, settings.max_resolution)

    def work(runtime: ModelRuntime, deadline: Deadline, timer: StageTimer) -> Animation:
        body = Body.of(req.pose, req.padded_betas(runtime.info.default_betas), req.transl)
        return animate(
            runtime,
            body,
            req.resolution,
            req.normals,
            deadline,
            timer,
            settings.band_lipschitz,
            settings.fine_band_lipschitz,
            settings.max_faces,
        )

    result, timer = await run_admitted(request, state, resolution_cost(req.resolution), work)
    headers = _headers(result, timer) | outside_training(state, req.given_betas)
    return Response(result.glb, media_type=MEDIA_TYPE, headers=headers)


def animate_router(max_resolution: int) -> APIRouter:
    """``POST /animate``, described with the resolution cap of this server."""
    router = APIRouter()
    router.add_api_route(
        "/animate",
        animate_endpoint,
        methods=["POST"],
        openapi_extra=_openapi(max_resolution),
        response_class=Response,
    )
    return router
