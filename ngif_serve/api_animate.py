"""``POST /animate``: JSON pose in, GLB out."""

from __future__ import annotations

import asyncio
import contextvars
import time
from functools import partial
from typing import Any

from fastapi import APIRouter, Request, Response
from pydantic import ValidationError

from ngif_serve.admission import OverloadedError
from ngif_serve.errors import ApiError, invalid_body
from ngif_serve.glb import MEDIA_TYPE
from ngif_serve.meshing import EmptySurfaceError, MeshTooLargeError
from ngif_serve.pipeline import Animation, animate
from ngif_serve.runtime import Body
from ngif_serve.schemas import AnimateRequest, request_schema
from ngif_serve.state import AppState, ServerState
from ngif_serve.timing import Deadline, DeadlineExceededError, StageTimer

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
_ERROR_SCHEMA = {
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
            **{str(code): {"description": t, "content": _ERROR_SCHEMA} for code, t in _ERRORS.items()},
        },
    }


async def _read_body(request: Request, limit: int, timeout: float) -> bytes:
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > limit:
        raise ApiError(413, "body_too_large", f"request body over {limit} bytes")
    chunks, size = [], 0
    try:
        async with asyncio.timeout(timeout):
            async for chunk in request.stream():
                size += len(chunk)
                if size > limit:
                    raise ApiError(413, "body_too_large", f"request body over {limit} bytes")
                chunks.append(chunk)
    except TimeoutError:
        message = f"request body not received within {timeout:g} s"
        raise ApiError(408, "body_timeout", message, headers={"Connection": "close"}) from None
    return b"".join(chunks)


def _parse(body: bytes, max_resolution: int) -> AnimateRequest:
    try:
        req = AnimateRequest.model_validate_json(body)
    except ValidationError as exc:
        raise invalid_body(exc) from None
    req = req.capped(max_resolution)
    if req.resolution > max_resolution:
        detail = [
            {
                "loc": "resolution",
                "type": "less_than_equal",
                "msg": f"this server allows at most {max_resolution}",
            }
        ]
        raise ApiError(422, "resolution_too_high", "resolution above the server's cap", detail)
    return req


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


async def _run(state: ServerState, req: AnimateRequest, deadline: Deadline, timer: StageTimer) -> Animation:
    assert state.runtime is not None
    body = Body.of(req.pose, req.padded_betas(state.runtime.info.default_betas), req.transl)
    work = partial(
        animate,
        state.runtime,
        body,
        req.resolution,
        req.normals,
        deadline,
        timer,
        state.settings.band_lipschitz,
        state.settings.fine_band_lipschitz,
        state.settings.max_faces,
    )
    context = contextvars.copy_context()  # keeps the request id in the worker's log lines
    return await asyncio.get_running_loop().run_in_executor(state.executor, context.run, work)


async def _watch_client(request: Request, deadline: Deadline) -> None:
    """Return when the client closes the connection, having told ``deadline`` (the body is read:
    the next message is the disconnect), so queued work never starts and running work stops."""
    while (await request.receive())["type"] != "http.disconnect":
        pass
    deadline.client_gone()


async def animate_endpoint(request: Request, state: AppState) -> Response:
    """Animate the model for a pose and return the mesh as GLB."""
    settings = state.settings
    body = await _read_body(request, settings.max_body_bytes, settings.body_timeout_s)
    req = _parse(body, settings.max_resolution)
    retry = {"Retry-After": str(settings.retry_after_s)}
    if not state.ready:
        raise ApiError(503, "not_ready", state.reason(), headers=retry)
    start = time.perf_counter()
    deadline = Deadline(settings.deadline_s)
    timer = StageTimer()
    client = asyncio.create_task(_watch_client(request, deadline))
    try:
        async with state.admission.slot(deadline.remaining(), client, cost=(req.resolution / 256) ** 2):
            timer.add("queue", time.perf_counter() - start)
            result = await _run(state, req, deadline, timer)
    except OverloadedError as exc:
        raise ApiError(503, "overloaded", f"server busy: {exc}", headers=retry) from None
    except DeadlineExceededError as exc:
        raise ApiError(504, "deadline_exceeded", f"{exc} ({settings.deadline_s:g} s)") from None
    except EmptySurfaceError as exc:
        raise ApiError(422, "empty_surface", f"no surface for this pose: {exc}") from None
    except MeshTooLargeError as exc:
        raise ApiError(422, "mesh_too_large", f"the mesh is too large: {exc} (--max-faces)") from None
    finally:
        client.cancel()
    timer.add("total", time.perf_counter() - start)
    state.metrics.observe_stages(timer.seconds)
    return Response(result.glb, media_type=MEDIA_TYPE, headers=_headers(result, timer))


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
