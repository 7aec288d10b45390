"""Admission control: a fixed number of requests in flight, a bounded queue, a deadline."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from ngif_serve.timing import ClientGoneError, DeadlineExceededError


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

    @property
    def idle(self) -> bool:
        """No request holds or waits for a slot."""
        return self.inflight == 0 and self.queued == 0

    @asynccontextmanager
    async def slot(self, timeout: float, abandoned: asyncio.Future) -> AsyncIterator[None]:
        """Hold a slot: ``OverloadedError`` at once when full, ``DeadlineExceededError`` after
        ``timeout``, ``ClientGoneError`` as soon as ``abandoned`` is done (the client left the queue)."""
        if self._semaphore.locked() and self.queued >= self.queue_limit:
            raise OverloadedError(f"{self.inflight} in flight and {self.queued} queued")
        self.queued += 1
        try:
            await self._acquire(timeout, abandoned)
        finally:
            self.queued -= 1
        self.inflight += 1
        try:
            yield
        finally:
            self.inflight -= 1
            self._semaphore.release()

    async def _acquire(self, timeout: float, abandoned: asyncio.Future) -> None:
        acquire = asyncio.ensure_future(self._semaphore.acquire())
        try:
            await asyncio.wait(
                (acquire, abandoned), timeout=max(timeout, 0.0), return_when=asyncio.FIRST_COMPLETED
            )
        finally:
            acquired = acquire.done()
            if not acquired:  # a wake-up that races the cancel is passed on, or given back here
                acquire.cancel()
                acquire.add_done_callback(lambda task: task.cancelled() or self._semaphore.release())
        if acquired:
            return
        if abandoned.done():
            raise ClientGoneError("client closed the connection while queued")
        raise DeadlineExceededError("deadline passed while queued")
