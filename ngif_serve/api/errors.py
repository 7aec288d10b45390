"""JSON error responses: one shape for every error, never echoing request values."""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from pydantic import ValidationError
from starlette.exceptions import HTTPException
from starlette.requests import ClientDisconnect

from ngif_serve.engine.timing import ClientGoneError

log = logging.getLogger("ngif_serve")
MAX_DETAILS = 20
CLIENT_CLOSED = 499  # nginx's "client closed request": logged and counted, never a 5xx


class ApiError(Exception):
    """An error with an HTTP status, a stable code and a human message."""

    def __init__(
        self,
        status: int,
        code: str,
        message: str,
        details: list[dict[str, Any]] | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(message)
        self.status, self.code, self.message = status, code, message
        self.details = details or []
        self.headers = headers or {}


def validation_details(errors: list[Any]) -> list[dict[str, str]]:
    """Location, type and message of the first pydantic errors (not their input, which may be NaN)."""
    return [
        {
            "loc": ".".join(str(p) for p in e.get("loc", ())),
            "type": str(e.get("type")),
            "msg": str(e.get("msg")),
        }
        for e in errors[:MAX_DETAILS]
    ]


def invalid_body(exc: ValidationError) -> ApiError:
    """400 for a body that is not JSON, 422 for JSON that breaks the schema."""
    errors = exc.errors(include_input=False, include_url=False)
    if any(e["type"] == "json_invalid" for e in errors):
        return ApiError(400, "invalid_json", "request body is not valid JSON", validation_details(errors))
    return ApiError(
        422, "invalid_request", "request body does not match the schema", validation_details(errors)
    )


def error_response(error: ApiError) -> JSONResponse:
    body = {"error": {"code": error.code, "message": error.message, "details": error.details}}
    return JSONResponse(body, status_code=error.status, headers=error.headers)


async def _api_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, ApiError)
    return error_response(exc)


async def _request_validation(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    details = validation_details(list(exc.errors()))
    return error_response(ApiError(422, "invalid_request", "request does not match the schema", details))


async def _http_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, HTTPException)
    code = {404: "not_found", 405: "method_not_allowed", 413: "body_too_large"}.get(
        exc.status_code, "http_error"
    )
    return error_response(ApiError(exc.status_code, code, str(exc.detail), headers=dict(exc.headers or {})))


async def _client_closed(_: Request, exc: Exception) -> Response:
    """The client went away (mid-body, queued or while its mesh was made): no one to answer, and
    not a server fault."""
    assert isinstance(exc, ClientDisconnect | ClientGoneError)
    return Response(status_code=CLIENT_CLOSED)


async def _unexpected(_: Request, exc: Exception) -> JSONResponse:
    log.exception("unhandled error: %s", type(exc).__name__)
    return error_response(ApiError(500, "internal", "internal server error"))


def install_error_handlers(app: FastAPI) -> None:
    """Route every error through ``error_response``."""
    app.add_exception_handler(ApiError, _api_error)
    app.add_exception_handler(RequestValidationError, _request_validation)
    app.add_exception_handler(HTTPException, _http_error)
    app.add_exception_handler(ClientDisconnect, _client_closed)
    app.add_exception_handler(ClientGoneError, _client_closed)
    app.add_exception_handler(Exception, _unexpected)
