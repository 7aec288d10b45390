"""Server settings: one field per CLI flag (``--max-inflight`` ↔ ``max_inflight``), with its help."""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

from ngif_serve.engine.backends import BACKENDS
from ngif_serve.engine.cores import available_cores
from ngif_serve.engine.extraction import BAND_LIPSCHITZ, FINE_BAND_LIPSCHITZ, STEEP_SLOPE
from ngif_serve.engine.limits import MAX_RESOLUTION, MIN_RESOLUTION


def default_model_path() -> Path:
    """The model shipped inside the package (``ngif_serve/models/default.onnx``)."""
    return Path(str(files("ngif_serve") / "models" / "default.onnx"))


def _flag(
    help_text: str, minimum: float | None = None, maximum: float | None = None, **argparse_kw: Any
) -> dict[str, Any]:
    """Field metadata for the CLI: help text, bounds, other ``add_argument`` keywords."""
    return {"help": help_text, "minimum": minimum, "maximum": maximum, **argparse_kw}


@dataclass(frozen=True)
class Settings:
    """Everything the app factory needs; defaults are the CLI defaults."""

    model: Path | None = field(
        default=None, metadata=_flag("ONNX model file (default: the bundled models/default.onnx)", type=Path)
    )
    host: str = field(default="127.0.0.1", metadata=_flag("address to bind (0.0.0.0 in a container)"))
    port: int = field(default=8000, metadata=_flag("TCP port (0: any free port)", 0, 65535))
    max_inflight: int = field(default=1, metadata=_flag("requests computed at once", 1))
    max_queue: int = field(
        default=8, metadata=_flag("requests waiting for a slot beyond those; more get 503", 0)
    )
    deadline_s: float = field(
        default=60.0, metadata=_flag("per-request deadline, queueing included; past it 504", 0)
    )
    retry_after_s: int = field(default=2, metadata=_flag("Retry-After (seconds) sent with 503", 0))
    max_body_bytes: int = field(default=16384, metadata=_flag("request body limit; larger bodies get 413", 1))
    max_frames: int = field(
        default=600,
        metadata=_flag(
            "cap on the frames of a POST /animate/sequence motion (after --every); more get 413", 1
        ),
    )
    max_sequence_bytes: int = field(
        default=8 << 20, metadata=_flag("POST /animate/sequence body limit; larger bodies get 413", 1)
    )
    max_resolution: int = field(
        default=256, metadata=_flag("cap on a request's 'resolution'", MIN_RESOLUTION, MAX_RESOLUTION)
    )
    max_faces: int = field(
        default=500_000,
        metadata=_flag(
            "cap on a mesh's triangles (a GLB of about 24 bytes per face); larger meshes get 422. "
            "A body at 256³ has about 90k",
            1,
        ),
    )
    threads: int = field(
        default=available_cores(),
        metadata=_flag("network calls side by side, one core each; default: usable cores (cgroup quota)", 1),
    )
    # Small enough that the coarse levels of the narrow band still split over all workers; larger
    # chunks are no faster (docs/benchmarks.md)
    chunk_points: int = field(default=1024, metadata=_flag("points per network call", 1))
    device: str = field(
        default="cpu",
        metadata=_flag(
            "where the network runs: cpu (onnxruntime), openvino (OpenVINO's CPU runtime, the extra "
            "[openvino]) or cuda (onnxruntime-gpu, the extra [gpu]); the model's reference outputs are "
            "checked there at load (docs/deploy.md)",
            choices=BACKENDS,
        ),
    )
    band_lipschitz: float = field(
        default=BAND_LIPSCHITZ,
        metadata=_flag(
            "bound on |grad sdf| assumed by the narrow band above the finest level (larger: safer, slower)",
            0,
        ),
    )
    fine_band_lipschitz: float = field(
        default=FINE_BAND_LIPSCHITZ,
        metadata=_flag(
            f"the same bound at the finest level, where the field is no steeper than {STEEP_SLOPE} "
            "across the parent cell (elsewhere --band-lipschitz holds); 2: about 1.5x more queries at 256³",
            0,
        ),
    )
    warmup_resolution: int = field(
        default=32,
        metadata=_flag("resolution of the warm-up mesh run before ready", MIN_RESOLUTION, MAX_RESOLUTION),
    )
    header_timeout_s: float = field(
        default=10.0,
        metadata=_flag(
            "a connection that has not sent a request's headers this long after opening or after its "
            "previous response is closed",
            0.1,
        ),
    )
    body_timeout_s: float = field(
        default=10.0,
        metadata=_flag("a request body not received in full this long after its headers: 408", 0.1),
    )
    keep_alive_s: int = field(
        default=5, metadata=_flag("an idle keep-alive connection (nothing received) is closed after this", 1)
    )
    max_connections: int = field(
        default=512,
        metadata=_flag(
            "open connections at most; past it the one waiting longest for headers is closed "
            "(keep below the open-file limit, ulimit -n)",
            1,
        ),
    )
    drain_s: float = field(
        default=30.0,
        metadata=_flag(
            "on SIGTERM, readiness answers 503 (the listener stays open) until the requests in flight "
            "and queued are done, for at most this long",
            0,
        ),
    )
    graceful_timeout_s: float = field(
        default=30.0,
        metadata=_flag("after the drain, time for open connections to finish before they are cut", 0),
    )
    log_level: str = field(
        default="info",
        metadata=_flag("log level (JSON lines on stderr)", choices=("debug", "info", "warning", "error")),
    )

    @property
    def model_path(self) -> Path:
        return self.model if self.model is not None else default_model_path()
