"""Admission control: a fixed number of requests in flight, a bounded queue, a deadline.

A request that would wait past its deadline is refused at once (503) instead of queued to time
out (504): the expected wait is the work ahead of it and its own (queued and in-flight costs, in
full) times the measured seconds per unit of cost, shared by the slots, with a 25 % margin for
requests slower than the average. A request's cost is what the caller says (the animate route:
(resolution / 256)², as the narrow band's queries and the mesh grow); the seconds per unit are an
average over completed holds, unknown (no refusal) until one.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from ngif_serve.engine.timing import ClientGoneError, DeadlineExceededError


class OverloadedError(Exception):
    """All slots are busy and the queue is full."""


_SMOOTHING = 0.3  # weight of the latest hold in the seconds-per-cost average
_MARGIN = 1.25  # the expected wait is stretched by this before it is compared with the deadline


class Admission:
    """``slots`` concurrent holders; up to ``queue_limit`` more wait (FIFO) for a slot."""

    def __init__(self, slots: int, queue_limit: int) -> None:
        self.slots = slots
        self.queue_limit = queue_limit
        self.queued = 0
        self.inflight = 0
        self.seconds_per_cost: float | None = None
        self._queued_cost = 0.0
        self._inflight_cost = 0.0
        self._semaphore = asyncio.Semaphore(slots)

    def expected_wait(self, cost: float) -> float | None:
        """Seconds until a request of ``cost`` arriving now would be done; None before any hold."""
        if self.seconds_per_cost is None:
            return None
        ahead = self._queued_cost + self._inflight_cost
        return _MARGIN * self.seconds_per_cost * (ahead / self.slots + cost)

    @property
    def idle(self) -> bool:
        """No request holds or waits for a slot."""
        return self.inflight == 0 and self.queued == 0

    @asynccontextmanager
    async def slot(self, timeout: float, abandoned: asyncio.Future, cost: float = 1.0) -> AsyncIterator[None]:
        """Hold a slot: ``OverloadedError`` at once when full or when the expected wait passes
        ``timeout``, ``DeadlineExceededError`` after ``timeout``, ``ClientGoneError`` as soon as
        ``abandoned`` is done (the client left the queue)."""
        if self._semaphore.locked():
            if self.queued >= self.queue_limit:
                raise OverloadedError(f"{self.inflight} in flight and {self.queued} queued")
            wait = self.expected_wait(cost)
            if wait is not None and wait > timeout:
                raise OverloadedError(
                    f"expected done in {wait:.1f} s, past the deadline ({timeout:.1f} s left)"
                )
        self.queued += 1
        self._queued_cost += cost
        try:
            await self._acquire(timeout, abandoned)
        finally:
            self.queued -= 1
            self._queued_cost -= cost
        self.inflight += 1
        self._inflight_cost += cost
        start = time.perf_counter()
        try:
            yield
            self._observe((time.perf_counter() - start) / cost)  # only holds that completed
        finally:
            self.inflight -= 1
            self._inflight_cost -= cost
            self._semaphore.release()

    def _observe(self, seconds_per_cost: float) -> None:
        previous = self.seconds_per_cost
        self.seconds_per_cost = (
            seconds_per_cost if previous is None else previous + _SMOOTHING * (seconds_per_cost - previous)
        )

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
