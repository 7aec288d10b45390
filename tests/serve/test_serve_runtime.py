"""Chunked network calls: side by side on the pool, in order, small sets on the caller's thread,
and a passed deadline stops the call."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
from fake_model import POSES

from ngif_serve.engine.graph_cut import prune_to_outputs
from ngif_serve.engine.model_file import read_model
from ngif_serve.engine.runtime import MIN_SPLIT, Body, GraphSession, ModelRuntime
from ngif_serve.engine.timing import DeadlineExceededError

BODY = Body.of(POSES["walk"], [0.0] * 10, [0.0] * 3)


@pytest.fixture(scope="module")
def runtime(fake_model: Path) -> ModelRuntime:
    model, info = read_model(fake_model)
    return ModelRuntime(model, info, threads=2, chunk_points=MIN_SPLIT)


def points(n: int) -> np.ndarray:
    return np.random.default_rng(n).uniform(-1.0, 2.0, (n, 3)).astype(np.float32)


def test_chunks_come_back_in_order(runtime: ModelRuntime, fake_model: Path) -> None:
    model, _ = read_model(fake_model)
    whole = GraphSession(prune_to_outputs(model, ["sdf"]))
    query = points(7 * MIN_SPLIT + 13)  # 8 chunks on 2 workers, the last one short
    threads: set[str] = set()

    def check() -> None:
        threads.add(threading.current_thread().name)

    np.testing.assert_array_equal(runtime.sdf(BODY, query, check), whole.run(BODY, query)["sdf"])
    assert threads and all(name.startswith("ngif-onnx") for name in threads)
    normals = runtime.normals(BODY, query, check)
    np.testing.assert_array_equal(
        normals,
        GraphSession(prune_to_outputs(model, ["normals"])).run(BODY, query)["normals"],
    )


def _pose_stage_runs(runtime: ModelRuntime, monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The names ("sdf", "normals") of the graphs whose pose stage runs, one entry per run, from now on."""
    runs: list[str] = []
    for name, session in (("sdf", runtime.sdf_graph), ("normals", runtime.normals_graph)):
        assert session is not None and session.pose_graph is not None
        run = session.pose_graph.run
        monkeypatch.setattr(
            session.pose_graph, "run", lambda feeds, run=run, name=name: runs.append(name) or run(feeds)
        )
    return runs


def test_the_pose_stage_runs_once_per_call_not_per_chunk(
    runtime: ModelRuntime, monkeypatch: pytest.MonkeyPatch
) -> None:
    runs = _pose_stage_runs(runtime, monkeypatch)
    for name, call in (("sdf", runtime.sdf), ("normals", runtime.normals)):
        call(BODY, points(7 * MIN_SPLIT), lambda: None)  # 7 chunks
        assert runs.count(name) == 1


def test_a_bound_body_runs_each_pose_stage_once_for_all_its_calls(
    runtime: ModelRuntime, monkeypatch: pytest.MonkeyPatch
) -> None:
    runs = _pose_stage_runs(runtime, monkeypatch)
    bound = runtime.bind(BODY)
    for n in (3 * MIN_SPLIT, 100, 5 * MIN_SPLIT):  # the levels of one grid, then its vertices
        np.testing.assert_array_equal(
            bound.sdf(points(n), lambda: None), runtime.sdf(BODY, points(n), lambda: None)
        )
    bound.normals(points(200), lambda: None)
    bound.normals(points(300), lambda: None)
    assert runs.count("normals") == 1 and runs.count("sdf") == 1 + 3  # once bound, once per unbound call


def test_chunks_fill_whole_rounds_evenly(fake_model: Path) -> None:
    """No round of chunks runs one short chunk alone: 2 rounds of 2 workers, 4 chunks of one length."""
    model, info = read_model(fake_model)
    sizes: list[int] = []
    runtime = ModelRuntime(
        model, info, threads=2, chunk_points=4 * MIN_SPLIT, count=lambda _, n: sizes.append(n)
    )
    runtime.sdf(BODY, points(2 * 4 * MIN_SPLIT + 300), lambda: None)
    assert len(sizes) == 4 and max(sizes) - min(sizes) < 4 and max(sizes) <= 4 * MIN_SPLIT


def test_a_small_set_runs_on_the_callers_thread(runtime: ModelRuntime) -> None:
    threads: list[str] = []
    runtime.sdf(BODY, points(MIN_SPLIT), lambda: threads.append(threading.current_thread().name))
    assert threads == [threading.current_thread().name]


def test_a_passed_deadline_stops_the_call(runtime: ModelRuntime) -> None:
    passed: list[int] = []
    lock = threading.Lock()

    def check() -> None:  # like Deadline.check: once passed, it stays passed
        with lock:
            if len(passed) >= 2:
                raise DeadlineExceededError("deadline passed")
            passed.append(1)

    with pytest.raises(DeadlineExceededError):
        runtime.sdf(BODY, points(40 * MIN_SPLIT), check)
    assert len(passed) == 2  # no chunk after the failure reached the network
