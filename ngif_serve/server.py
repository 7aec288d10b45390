"""Running the app under uvicorn, with readiness dropping as soon as shutdown starts."""

from __future__ import annotations

from types import FrameType

import uvicorn

from ngif_serve.app import create_app
from ngif_serve.logs import log_config
from ngif_serve.settings import Settings
from ngif_serve.state import ServerState


class _DrainingServer(uvicorn.Server):
    """On SIGINT/SIGTERM: report not ready, stop accepting, finish in-flight requests, exit."""

    def __init__(self, config: uvicorn.Config, state: ServerState) -> None:
        super().__init__(config)
        self.state = state

    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        self.state.draining = True
        super().handle_exit(sig, frame)


def serve(settings: Settings) -> None:
    """Serve until a signal; in-flight requests get ``settings.graceful_timeout_s`` to finish."""
    app = create_app(settings)
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        log_config=log_config(settings.log_level),
        access_log=False,
        timeout_graceful_shutdown=int(settings.graceful_timeout_s),
        server_header=False,
    )
    _DrainingServer(config, app.state.ngif).run()
