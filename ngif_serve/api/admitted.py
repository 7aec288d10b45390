"""Model work for one request, through admission control: readiness, deadline, a slot of the
request's cost, the worker pool, a client that leaves, and the pipeline's errors as ``ApiError``."""

from __future__ import annotations

import asyncio
import contextvars
import time
from collections.abc import Callable
from typing import TypeVar

from fastapi import Request

from ngif_serve.api.admission import OverloadedError
from ngif_serve.api.errors import ApiError
from ngif_serve.api.state import ServerState
from ngif_serve.engine.meshing import EmptySurfaceError, MeshTooLargeError
from ngif_serve.engine.runtime import ModelRuntime
from ngif_serve.engine.timing import Deadline, DeadlineExceededError, StageTimer

T = TypeVar("T")
Work = Callable[[ModelRuntime, Deadline, StageTimer], T]


async def _watch_client(request: Request, deadline: Deadline) -> None:
    """Return when the client closes the connection, having told ``deadline`` (the body is read:
    the next message is the disconnect), so queued work never starts and running work stops."""
    while (await request.receive())["type"] != "http.disconnect":
        pass
    deadline.client_gone()


async def run_admitted(
    request: Request, state: ServerState, cost: float, work: Work[T]
) -> tuple[T, StageTimer]:
    """``work(runtime, deadline, timer)`` on a worker thread once a slot of ``cost`` is held; its
    result and the timer (stages, ``queue`` and ``total``). 503 not ready or overloaded, 504 past the
    deadline, 422 for an empty surface or a mesh over the face cap."""
    settings = state.settings
    retry = {"Retry-After": str(settings.retry_after_s)}
    if not state.ready:
        raise ApiError(503, "not_ready", state.reason(), headers=retry)
    runtime = state.runtime
    assert runtime is not None
    start = time.perf_counter()
    deadline = Deadline(settings.deadline_s)
    timer = StageTimer()
    client = asyncio.create_task(_watch_client(request, deadline))
    context = contextvars.copy_context()  # keeps the request id in the worker's log lines
    try:
        async with state.admission.slot(deadline.remaining(), client, cost=cost):
            timer.add("queue", time.perf_counter() - start)
            result = await asyncio.get_running_loop().run_in_executor(
                state.executor, context.run, work, runtime, deadline, timer
            )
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
    return result, timer


def resolution_cost(resolution: int) -> float:
    """One mesh's admission cost: (resolution / 256)², as the narrow band's queries grow."""
    return (resolution / 256) ** 2
