"""The app's shared state: model (once loaded), readiness, admission, worker threads, metrics."""

from __future__ import annotations

import logging
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Annotated

from fastapi import Depends, Request

from ngif_serve.api.admission import Admission
from ngif_serve.api.prometheus import Metrics
from ngif_serve.api.settings import Settings
from ngif_serve.engine.backends import BackendError
from ngif_serve.engine.model_file import ModelError
from ngif_serve.engine.pipeline import animate
from ngif_serve.engine.runtime import Body, ModelRuntime, load_runtime
from ngif_serve.engine.timing import Deadline, StageTimer

log = logging.getLogger("ngif_serve")


class ServerState:
    """Ready once the model is loaded and warmed up, and until draining starts."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.runtime: ModelRuntime | None = None
        self.not_ready_reason = "model loading"
        self.draining = False
        self.admission = Admission(settings.max_inflight, settings.max_queue)
        self.executor = ThreadPoolExecutor(settings.max_inflight, thread_name_prefix="ngif-animate")
        self.metrics = Metrics(lambda: self.admission.queued, lambda: self.admission.inflight)

    @property
    def ready(self) -> bool:
        return self.runtime is not None and not self.draining

    def reason(self) -> str:
        return "draining" if self.draining else self.not_ready_reason

    def load_model(self) -> None:
        """Read, check and warm up the model (blocking); on failure stay not ready and log one line."""
        path = self.settings.model_path
        try:
            runtime = load_runtime(
                path,
                self.settings.threads,
                self.settings.chunk_points,
                self.metrics.count_queries,
                self.settings.device,
            )
            warm = Deadline(600.0)
            animate(
                runtime,
                Body.of([0.0] * 72, [0.0] * 10, [0.0] * 3),
                self.settings.warmup_resolution,
                "network",
                warm,
                StageTimer(),
                self.settings.band_lipschitz,
                self.settings.fine_band_lipschitz,
            )
        except (ModelError, BackendError) as exc:
            self._fail(path, str(exc))
            return
        except Exception as exc:  # onnxruntime load errors, a warm-up that fails, ...
            self._fail(path, f"{path}: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
            return
        self.runtime = runtime
        self.metrics.ready.set(1)
        fields = {"model": str(path), "version": runtime.info.version, "device": runtime.backend}
        log.info("model ready", extra={"fields": fields})

    def _fail(self, path: Path, reason: str) -> None:
        """Log ``reason`` in full; clients see it with the model's file name instead of its path."""
        log.error("model not loaded: %s (serving live, not ready)", reason)
        self.not_ready_reason = f"model not loaded: {reason.replace(str(path), path.name)}"


def server_state(request: Request) -> ServerState:
    """The app's state, as a FastAPI dependency of the routes (tests may swap it through
    ``app.dependency_overrides[server_state]``)."""
    return request.app.state.ngif


AppState = Annotated[ServerState, Depends(server_state)]  # a route's parameter type for the state
