"""Per-request stage timing (for ``Server-Timing`` and metrics) and deadlines."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager


class DeadlineExceededError(Exception):
    """The request ran past its deadline."""


class ClientGoneError(Exception):
    """The client closed its connection: no one will read the answer."""


class Deadline:
    """A point in ``time.monotonic()`` time, and whether the client is still there: ``check`` (from
    any thread) raises once the time has passed or ``client_gone`` was called."""

    def __init__(self, seconds: float) -> None:
        self.at = time.monotonic() + seconds
        self._gone = threading.Event()

    def remaining(self) -> float:
        return self.at - time.monotonic()

    def client_gone(self) -> None:
        self._gone.set()

    def check(self) -> None:
        if self._gone.is_set():
            raise ClientGoneError("client closed the connection")
        if time.monotonic() >= self.at:
            raise DeadlineExceededError("request deadline exceeded")


class StageTimer:
    """Accumulates wall time per named stage, in seconds."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - start)

    def add(self, name: str, seconds: float) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds

    def server_timing(self) -> str:
        """``Server-Timing`` header value, durations in milliseconds."""
        return ", ".join(f"{name};dur={sec * 1000:.1f}" for name, sec in self.seconds.items())
