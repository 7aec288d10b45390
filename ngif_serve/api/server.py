"""Running the app under uvicorn, with readiness dropping as soon as shutdown starts."""

from __future__ import annotations

import logging
import signal
import socket
import time
from functools import partial
from types import FrameType

import uvicorn

from ngif_serve.api.app import create_app
from ngif_serve.api.connections import BoundedH11Protocol
from ngif_serve.api.logs import log_config
from ngif_serve.api.settings import Settings
from ngif_serve.api.state import ServerState

log = logging.getLogger("ngif_serve")


class _DrainingServer(uvicorn.Server):
    """On SIGINT/SIGTERM, drain: readiness answers 503 and new requests get 503 while the listener
    stays open and the requests in flight or queued finish, for up to ``drain_s``; then stop
    accepting, give open connections ``graceful_timeout_s``, and exit (status 0). A second signal
    ends the drain at once."""

    def __init__(self, config: uvicorn.Config, state: ServerState) -> None:
        super().__init__(config)
        self.state = state
        self.drain_until: float | None = None

    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        if self.drain_until is not None:
            super().handle_exit(sig, frame)
            return
        self.state.draining = True
        self.drain_until = time.monotonic() + self.state.settings.drain_s
        log.info("draining", extra={"fields": {"signal": signal.Signals(sig).name}})

    async def on_tick(self, counter: int) -> bool:
        drained = self.drain_until is not None and (
            self.state.admission.idle or time.monotonic() >= self.drain_until
        )
        return drained or await super().on_tick(counter)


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
    """Serve until a signal, then drain (``_DrainingServer``). ``BindError`` before anything starts
    when the address cannot be had."""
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
