"""The app factory."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from importlib.resources import files
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse

from ngif_serve import __version__
from ngif_serve.api.errors import install_error_handlers
from ngif_serve.api.middleware import RequestContextMiddleware
from ngif_serve.api.routes.animate import animate_router
from ngif_serve.api.routes.ops import router as ops_router
from ngif_serve.api.routes.sequence import router as sequence_router
from ngif_serve.api.settings import Settings
from ngif_serve.api.state import ServerState
from ngif_serve.api.static_files import ViewerFiles

STATIC_DIR = Path(str(files("ngif_serve") / "static"))


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the ASGI app; the model loads in the background after startup (ready until then: 503)."""
    state = ServerState(settings or Settings())

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        loading = asyncio.create_task(asyncio.to_thread(state.load_model))
        try:
            yield
        finally:
            state.draining = True
            await loading
            state.executor.shutdown(wait=True)

    app = FastAPI(  # no /docs or /redoc: they load their JavaScript from a CDN
        docs_url=None,
        redoc_url=None,
        title="ngif-serve",
        version=__version__,
        lifespan=lifespan,
        summary="Neural-GIF: animate a clothed person from an SMPL pose; GLB out.",
    )
    app.state.ngif = state
    install_error_handlers(app)
    app.add_middleware(RequestContextMiddleware, metrics=state.metrics)
    app.include_router(animate_router(state.settings.max_resolution))
    app.include_router(sequence_router)
    app.include_router(ops_router)
    app.mount("/static", ViewerFiles(directory=STATIC_DIR), name="static")

    @app.get("/", include_in_schema=False)
    async def viewer() -> FileResponse:
        return FileResponse(STATIC_DIR / "index.html")

    return app
