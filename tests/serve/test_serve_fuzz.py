"""Schema fuzzing: ``POST /animate`` cases drawn from the server's own OpenAPI schema (schemathesis,
valid and invalid bodies alike) plus the hand-made bad bodies; none may get a 5xx, and every 4xx is
JSON with an error code. The run prints its counts by mode and status."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest
import requests
import schemathesis
from bad_inputs import UNPARSABLE, UNPROCESSABLE
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from schemathesis import GenerationMode
from serve_helpers import HOST, ServerProcess

FUZZ_CASES = 1000
RESOLUTION = 32  # the server's cap and the schema's minimum: every valid case meshes at 32³


def check(status: int, content_type: str, body: bytes) -> tuple[int, str]:
    """``status`` and the error code ("" for a 2xx), after checking it is no 5xx and that a 4xx is
    JSON with a code."""
    assert status < 500, body[:500]
    if status < 400:
        return status, ""
    assert content_type == "application/json", (status, content_type)
    code = json.loads(body)["error"]["code"]
    assert isinstance(code, str) and code
    return status, code


def report(counts: Counter[tuple[str, int, str]]) -> None:
    fuzzed = sum(n for (mode, *_), n in counts.items() if mode != "hand-made")
    print(f"\nfuzz: {fuzzed} schema cases + {counts.total() - fuzzed} hand-made, by mode and status:")
    for (mode, status, code), n in sorted(counts.items()):
        print(f"  {mode:9s} {status} {code:20s} {n:5d}")


@pytest.mark.slow
def test_fuzzed_and_hand_made_bodies_get_no_5xx(
    fake_model: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    srv = ServerProcess(tmp_path, "--model", str(fake_model), "--max-resolution", str(RESOLUTION))
    url = f"http://{HOST}:{srv.port}"
    counts: Counter[tuple[str, int, str]] = Counter()
    try:
        operation = schemathesis.openapi.from_url(f"{url}/openapi.json")["/animate"]["POST"]
        modes = st.one_of(*(operation.as_strategy(mode) for mode in GenerationMode))
        with requests.Session() as session:

            @given(modes)
            @settings(
                max_examples=FUZZ_CASES,
                derandomize=True,
                database=None,
                deadline=None,
                suppress_health_check=[HealthCheck.too_slow],
            )
            def fuzz(case: schemathesis.Case) -> None:
                reply = case.call(base_url=url, session=session, timeout=60)
                (content_type,) = reply.headers["content-type"]
                status, code = check(reply.status_code, content_type, reply.content)
                counts[case.meta.generation.mode.value, status, code] += 1

            fuzz()
            for body in (*UNPROCESSABLE.values(), *UNPARSABLE.values()):
                reply = session.post(
                    f"{url}/animate", data=body, headers={"Content-Type": "application/json"}, timeout=60
                )
                status, code = check(reply.status_code, reply.headers["content-type"], reply.content)
                counts["hand-made", status, code] += 1
        assert srv.metric('ngif_requests_total{method="POST",route="/animate",status="200"}') > 0
        assert not [r for r in srv.log_records() if r["level"] == "ERROR"]
    finally:
        srv.stop()
        with capsys.disabled():
            report(counts)
    assert sum(n for (mode, *_), n in counts.items() if mode != "hand-made") >= FUZZ_CASES
    # what the schema allows the server takes: a valid case fails only on the pose's surface
    assert {code for mode, _, code in counts if mode == "positive"} <= {"", "empty_surface"}
