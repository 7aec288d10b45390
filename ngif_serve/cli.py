"""``ngif-serve``: command-line entry point; one flag per ``Settings`` field."""

from __future__ import annotations

import argparse
from dataclasses import fields
from typing import Any

from ngif_serve import __version__
from ngif_serve.settings import Settings


def _bounded(kind: type, minimum: float | None) -> Any:
    def parse(text: str) -> Any:
        value = kind(text)
        if minimum is not None and value < minimum:
            raise argparse.ArgumentTypeError(f"must be ≥ {minimum:g}, got {text}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its error messages
    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ngif-serve",
        description="Serve an ngif ONNX model: POST /animate (JSON pose → GLB), a viewer at /, "
        "health at /v2/health/{live,ready}, metadata at /v2/models/ngif, Prometheus at /metrics.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    for f in fields(Settings):
        meta = dict(f.metadata)
        kind = meta.pop("type", type(f.default))
        minimum = meta.pop("minimum")
        parser.add_argument(
            "--" + f.name.replace("_", "-"), type=_bounded(kind, minimum), default=f.default, **meta
        )
    parser.add_argument("--version", action="version", version=f"ngif-serve {__version__}")
    return parser


def main(argv: list[str] | None = None) -> int:
    settings = Settings(**vars(build_parser().parse_args(argv)))
    from ngif_serve.server import serve  # imports uvicorn and onnxruntime: not needed for --help

    serve(settings)
    return 0
