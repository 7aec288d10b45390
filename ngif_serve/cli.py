"""``ngif-serve``: command-line entry point; one flag per ``Settings`` field."""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import Field, fields
from typing import Any, NoReturn

from ngif_serve import __version__
from ngif_serve.api.settings import Settings
from ngif_serve.engine.backends import BackendError, require


class OneLineErrorParser(argparse.ArgumentParser):
    """Usage errors as one line on stderr, ``PROG: error: …``, and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def bounded_type(kind: type, minimum: float | None, maximum: float | None) -> Any:
    def parse(text: str) -> Any:
        value = kind(text)
        if isinstance(value, float) and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
        if minimum is not None and value < minimum:
            raise argparse.ArgumentTypeError(f"must be ≥ {minimum:g}, got {text}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"must be ≤ {maximum:g}, got {text}")
        return value

    parse.__name__ = kind.__name__  # argparse names the type in its error messages
    return parse


def add_setting(parser: argparse.ArgumentParser, setting: Field) -> None:
    """The flag of one ``Settings`` field (``max_inflight`` → ``--max-inflight``), with its help,
    bounds and default."""
    meta = dict(setting.metadata)
    kind = meta.pop("type", type(setting.default))
    bounds = meta.pop("minimum"), meta.pop("maximum")
    parser.add_argument(
        "--" + setting.name.replace("_", "-"),
        type=bounded_type(kind, *bounds),
        default=setting.default,
        **meta,
    )


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(
        prog="ngif-serve",
        description="Serve an ngif ONNX model: POST /animate (JSON pose → GLB), a viewer at /, "
        "health at /v2/health/{live,ready}, metadata at /v2/models/ngif, Prometheus at /metrics.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    for setting in fields(Settings):
        add_setting(parser, setting)
    parser.add_argument("--version", action="version", version=f"ngif-serve {__version__}")
    return parser


def main(argv: list[str] | None = None) -> int:
    settings = Settings(**vars(build_parser().parse_args(argv)))
    from ngif_serve.api.server import BindError, serve  # imports uvicorn: not for --help

    try:
        require(settings.device)
        serve(settings)
    except (BackendError, BindError) as exc:
        print(f"ngif-serve: error: {exc}", file=sys.stderr)
        return 2
    return 0
