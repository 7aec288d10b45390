"""Operations endpoints (KServe v2 style): liveness, readiness, model metadata, Prometheus metrics."""

from __future__ import annotations

import json
import re
from typing import Any

from fastapi import APIRouter, Response
from fastapi.responses import JSONResponse

from ngif_serve.api.errors import ApiError
from ngif_serve.api.prometheus import CONTENT_TYPE
from ngif_serve.api.state import AppState
from ngif_serve.engine.contract import INPUTS, OUTPUTS

router = APIRouter()
MODEL_NAME = "ngif"
_PATH = re.compile(r"\S*[/\\]\S*")  # a separator and no spaces: a file or folder path


def _public(value: Any) -> Any:
    """``value`` with each path cut to its last name (JSON text parsed first): no server layout leaks."""
    if isinstance(value, dict):
        return {k: _public(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_public(v) for v in value]
    if isinstance(value, str) and value[:1] in ("{", "["):
        try:
            return _public(json.loads(value))
        except ValueError:
            return value
    if isinstance(value, str) and _PATH.fullmatch(value):
        return re.split(r"[/\\]", value.rstrip("/\\"))[-1]
    return value


def _tensors(spec: dict[str, list]) -> list[dict[str, Any]]:
    return [
        {"name": n, "datatype": "FP32", "shape": [d if isinstance(d, int) else -1 for d in dims]}
        for n, dims in spec.items()
    ]


@router.get("/v2/health/live")
async def live() -> dict[str, bool]:
    """200 while the process serves HTTP."""
    return {"live": True}


@router.get(
    "/v2/health/ready", responses={503: {"description": "Model not loaded, warming up, or draining."}}
)
async def ready(state: AppState) -> JSONResponse:
    """200 once the model is loaded and warmed up; 503 before that, on a broken model and while draining."""
    if state.ready:
        return JSONResponse({"ready": True})
    return JSONResponse({"ready": False, "reason": state.reason()}, status_code=503)


@router.get(
    "/v2/models/{name}",
    responses={404: {"description": "Unknown model."}, 503: {"description": "Not loaded."}},
)
async def model_metadata(name: str, state: AppState) -> dict[str, Any]:
    """Model metadata: tensors, version, the normals every mesh gets ("network", or "mesh" for a
    graph without a normals output) and the ``ngif.*`` properties of the ONNX file (names, no paths)."""
    if name != MODEL_NAME:
        raise ApiError(404, "not_found", f"unknown model name (this server serves {MODEL_NAME!r})")
    if state.runtime is None:
        raise ApiError(
            503, "not_ready", state.reason(), headers={"Retry-After": str(state.settings.retry_after_s)}
        )
    info = state.runtime.info
    return {
        "name": MODEL_NAME,
        "versions": [info.version],
        "platform": "onnxruntime_onnx",
        "inputs": _tensors(INPUTS),
        "outputs": _tensors({name: OUTPUTS[name] for name in info.outputs}),
        "parameters": {
            "normals": "network" if info.network_normals else "mesh",
            "file": _public(info.path),
            "file_sha256": info.file_sha256,
            "metadata": _public(info.metadata),
        },
    }


@router.get("/metrics", response_class=Response)
async def metrics(state: AppState) -> Response:
    """Prometheus text exposition."""
    return Response(state.metrics.render(), media_type=CONTENT_TYPE)
