"""Prometheus metrics, one registry per app (so tests can build several apps)."""

from __future__ import annotations

from collections.abc import Callable

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram, generate_latest

CONTENT_TYPE = "text/plain; version=0.0.4; charset=utf-8"
# Label values come from these sets only, so a client cannot grow the number of series: any
# other method is "other"; a request no route matched is "unmatched" (routes are the app's templates).
KNOWN_METHODS = frozenset({"GET", "HEAD", "POST", "PUT", "DELETE", "PATCH", "OPTIONS"})
OTHER_METHOD = "other"
UNMATCHED_ROUTE = "unmatched"
_BUCKETS = (0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0)


class Metrics:
    """Requests by status, latency per stage, queue depth, in-flight requests, network queries."""

    def __init__(self, queue_depth: Callable[[], float], inflight: Callable[[], float]) -> None:
        self.registry = CollectorRegistry()
        self.requests = Counter(
            "ngif_requests",
            "HTTP requests by route, method and status",
            ["route", "method", "status"],
            registry=self.registry,
        )
        self.latency = self._histogram(
            "ngif_request_duration_seconds", "HTTP request latency by route", "route"
        )
        self.stages = self._histogram("ngif_animate_stage_seconds", "POST /animate time per stage", "stage")
        self.queries = Counter(
            "ngif_network_queries",
            "Points evaluated by the network (warm-up and abandoned work included)",
            ["graph"],
            registry=self.registry,
        )
        self.ready = Gauge(
            "ngif_model_ready", "1 when the model is loaded and warmed up", registry=self.registry
        )
        Gauge("ngif_queue_depth", "Requests waiting for a slot", registry=self.registry).set_function(
            queue_depth
        )
        Gauge("ngif_inflight", "Requests holding a slot", registry=self.registry).set_function(inflight)

    def _histogram(self, name: str, documentation: str, label: str) -> Histogram:
        return Histogram(name, documentation, [label], buckets=_BUCKETS, registry=self.registry)

    def observe_request(self, route: str, method: str, status: int, seconds: float) -> None:
        method = method if method in KNOWN_METHODS else OTHER_METHOD
        self.requests.labels(route, method, str(status)).inc()
        self.latency.labels(route).observe(seconds)

    def observe_stages(self, stages: dict[str, float]) -> None:
        for stage, seconds in stages.items():
            self.stages.labels(stage).observe(seconds)

    def count_queries(self, graph: str, points: int) -> None:
        """Points evaluated by ``graph`` ("sdf" or "normals"), counted as each network call ends."""
        self.queries.labels(graph).inc(points)

    def render(self) -> bytes:
        return generate_latest(self.registry)
