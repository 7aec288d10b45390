"""Admission control: a fixed number of requests in flight, a bounded queue, a deadline."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from ngif_serve.timing import DeadlineExceededError


class OverloadedError(Exception):
    """All slots are busy and the queue is full."""


class Admission:
    """``slots`` concurrent holders; up to ``queue_limit`` more wait (FIFO) for a slot."""

    def __init__(self, slots: int, queue_limit: int) -> None:
        self.slots = slots
        self.queue_limit = queue_limit
        self.queued = 0
        self.inflight = 0
        self._semaphore = asyncio.Semaphore(slots)

    @asynccontextmanager
    async def slot(self, timeout: float) -> AsyncIterator[None]:
        """Hold a slot: ``OverloadedError`` at once when full, ``DeadlineExceededError`` after ``timeout``."""
        if self._semaphore.locked() and self.queued >= self.queue_limit:
            raise OverloadedError(f"{self.inflight} in flight and {self.queued} queued")
        self.queued += 1
        try:
            async with asyncio.timeout(max(timeout, 0.0)):
                await self._semaphore.acquire()
        except TimeoutError as exc:
            raise DeadlineExceededError("deadline passed while queued") from exc
        finally:
            self.queued -= 1
        self.inflight += 1
        try:
            yield
        finally:
            self.inflight -= 1
            self._semaphore.release()
