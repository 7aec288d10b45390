"""Bounded connections: uvicorn's h11 protocol with a deadline for each request's headers and a
cap on open connections that, when reached, closes the connection waiting longest for headers
(idle or slow) to make room, so idle and slow clients cannot keep out a normal one."""

from __future__ import annotations

import asyncio
import time
from typing import Any

from uvicorn.protocols.http.h11_impl import H11Protocol


class BoundedH11Protocol(H11Protocol):
    """A connection must deliver each request's headers within ``header_timeout_s`` of opening or
    of its previous response, or it is closed; past ``max_connections`` the one that has waited
    longest for headers is closed (this one when every other is busy with a request)."""

    def __init__(self, *args: Any, header_timeout_s: float, max_connections: int, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.header_timeout_s = header_timeout_s
        self.max_connections = max_connections
        self.waiting_since: float | None = None  # monotonic time; None while a request is handled
        self._header_timer: asyncio.TimerHandle | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:  # type: ignore[override]
        super().connection_made(transport)  # type: ignore[arg-type]
        self._await_headers()
        if len(self.connections) > self.max_connections:
            waiting = {
                c: c.waiting_since
                for c in self.connections
                if isinstance(c, BoundedH11Protocol) and c.waiting_since is not None
            }
            min(waiting, key=waiting.__getitem__).close()  # self is among them

    def connection_lost(self, exc: Exception | None) -> None:
        self._stop_waiting()
        super().connection_lost(exc)

    def handle_events(self) -> None:
        cycle = self.cycle
        super().handle_events()
        if self.cycle is not cycle:  # a request's headers are complete
            self._stop_waiting()

    def on_response_complete(self) -> None:
        self._await_headers()  # first: a pipelined request is handled within the call below
        super().on_response_complete()

    def close(self) -> None:
        """Close the connection (a request being read is dropped without an answer)."""
        self.transport.close()

    def _await_headers(self) -> None:
        self._stop_waiting()
        self.waiting_since = time.monotonic()
        self._header_timer = self.loop.call_later(self.header_timeout_s, self.close)

    def _stop_waiting(self) -> None:
        self.waiting_since = None
        if self._header_timer is not None:
            self._header_timer.cancel()
            self._header_timer = None
