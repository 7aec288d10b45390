"""Running the app under uvicorn, with readiness dropping as soon as shutdown starts."""

from __future__ import annotations

import logging
import socket
from functools import partial
from types import FrameType

import uvicorn

from ngif_serve.app import create_app
from ngif_serve.connections import BoundedH11Protocol
from ngif_serve.logs import log_config
from ngif_serve.settings import Settings
from ngif_serve.state import ServerState

log = logging.getLogger("ngif_serve")


class _DrainingServer(uvicorn.Server):
    """On SIGINT/SIGTERM: report not ready, stop accepting, finish in-flight requests, exit."""

    def __init__(self, config: uvicorn.Config, state: ServerState) -> None:
        super().__init__(config)
        self.state = state

    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        self.state.draining = True
        super().handle_exit(sig, frame)


class BindError(Exception):
    """The server cannot listen on the address it was given."""


def listen(host: str, port: int) -> list[socket.socket]:
    """Sockets bound to every address of ``host`` (as asyncio's ``create_server`` binds them)."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (OSError, UnicodeError) as exc:
        raise BindError(f"--host {host}: {getattr(exc, 'strerror', None) or exc}") from None
    sockets: list[socket.socket] = []
    try:
        for family, kind, proto, _, address in infos:
            sock = socket.socket(family, kind, proto)
            sockets.append(sock)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if family == socket.AF_INET6:
                sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
            sock.bind(address)
    except OSError as exc:
        for sock in sockets:
            sock.close()
        raise BindError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    return sockets


def serve(settings: Settings) -> None:
    """Serve until a signal; in-flight requests get ``settings.graceful_timeout_s`` to finish.
    ``BindError`` before anything starts when the address cannot be had."""
    sockets = listen(settings.host, settings.port)
    app = create_app(settings)
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        log_config=log_config(settings.log_level),
        access_log=False,
        timeout_graceful_shutdown=int(settings.graceful_timeout_s),
        timeout_keep_alive=settings.keep_alive_s,
        server_header=False,
        http=partial(
            BoundedH11Protocol,
            header_timeout_s=settings.header_timeout_s,
            max_connections=settings.max_connections,
        ),
    )
    for sock in sockets:
        host, port = sock.getsockname()[:2]
        log.info("listening on http://%s:%d", f"[{host}]" if ":" in host else host, port)
    _DrainingServer(config, app.state.ngif).run(sockets=sockets)
