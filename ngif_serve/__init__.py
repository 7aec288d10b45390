"""ngif_serve: the inference server (onnxruntime, no torch)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ngif")  # pyproject.toml's [project] version: the one source
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
