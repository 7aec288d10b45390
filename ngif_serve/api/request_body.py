"""Reading a request body under a size limit and a time limit (413 and 408 as ``ApiError``)."""

from __future__ import annotations

import asyncio

from fastapi import Request

from ngif_serve.api.errors import ApiError


async def read_body(request: Request, limit: int, timeout: float) -> bytes:
    """The whole body: 413 past ``limit`` bytes (declared or received), 408 after ``timeout`` s."""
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
