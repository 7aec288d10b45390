"""Atomic file writes: a file appears whole under its final name, or not at all."""

import contextlib
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path

_MKSTEMP_RANDOM = "[a-z0-9_]{8}"  # the random part of a tempfile.mkstemp name


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success fsync it and rename it onto `path`.

    On any exception the temporary file is removed and `path` is left as it was. The temporary
    name keeps the final suffix, so writers that pick a format from the suffix still work.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    mode = 0o666 & ~_umask()  # mkstemp makes 0600 files; give the result the usual permissions
    prefix, suffix = _affixes(final)
    fd, tmp_name = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=final.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, final)
    finally:
        tmp.unlink(missing_ok=True)


def _affixes(final: Path) -> tuple[str, str]:
    """Prefix and suffix of `final`'s temporaries: `.model.` and `.tmp.onnx` for `model.onnx`."""
    return f".{final.stem}.", f".tmp{final.suffix}"


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write `data` to `path` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write `text` (UTF-8) to `path` atomically."""
    atomic_write_bytes(path, text.encode())


def remove_stale_temporaries(folder: str | os.PathLike[str]) -> int:
    """Delete temporary files that a killed writer left in `folder`; return how many."""
    stale = list(Path(folder).glob(".*.tmp*")) if Path(folder).is_dir() else []
    for path in stale:
        path.unlink(missing_ok=True)
    return len(stale)


def remove_stale_temporaries_of(path: str | os.PathLike[str]) -> int:
    """Delete the temporaries that killed `atomic_path` writers of `path` left beside it; return how
    many. For outputs with one writer at a time: a running writer's temporary would go too."""
    final = Path(path)
    prefix, suffix = _affixes(final)
    name = re.compile(re.escape(prefix) + _MKSTEMP_RANDOM + re.escape(suffix))
    stale = [p for p in final.parent.iterdir() if name.fullmatch(p.name)] if final.parent.is_dir() else []
    for tmp in stale:
        tmp.unlink(missing_ok=True)
    return len(stale)
