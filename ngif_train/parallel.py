"""Run one function over many items in worker processes, with a progress bar, failing fast."""

import multiprocessing as mp
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ngif_serve.engine.atomic import remove_stale_temporaries


def run_parallel(
    fn: Callable[[Any], Any],
    items: Sequence[Any],
    *,
    workers: int,
    desc: str,
    initializer: Callable[..., None] | None = None,
    initargs: Iterable[Any] = (),
    progress: bool = True,
) -> list[Any]:
    """fn over items (in any order), `workers` processes (0 or 1: in this process).

    The first exception raised by `fn` stops the pool and is re-raised here; results finished
    before it stay wherever `fn` wrote them.
    """
    bar = tqdm(total=len(items), desc=desc, unit="frame", disable=not progress, dynamic_ncols=True)
    results: list[Any] = []
    try:
        if workers <= 1 or len(items) <= 1:
            if initializer is not None:
                initializer(*initargs)
            for item in items:
                results.append(fn(item))
                bar.update()
            return results
        ctx = mp.get_context("spawn")
        with ctx.Pool(min(workers, len(items)), initializer=initializer, initargs=tuple(initargs)) as pool:
            for result in pool.imap_unordered(fn, items):
                results.append(result)
                bar.update()
        return results
    finally:
        bar.close()


def complete_frames(
    fn: Callable[[str], Any],
    frame_ids: Sequence[str],
    output_of: Callable[[str], Path],
    *,
    workers: int,
    desc: str,
    initializer: Callable[..., None],
    initargs: Iterable[Any],
    progress: bool = True,
) -> int:
    """Resumable per-frame work: run `fn` on every frame whose output file does not exist yet.

    Temporary files that a killed run left beside the outputs are removed first. Returns the
    number of frames run.
    """
    folders = {output_of(f).parent for f in frame_ids}
    for folder in folders:
        remove_stale_temporaries(folder)
    todo = [f for f in frame_ids if not output_of(f).is_file()]
    run_parallel(
        fn, todo, workers=workers, desc=desc, initializer=initializer, initargs=initargs, progress=progress
    )
    return len(todo)
