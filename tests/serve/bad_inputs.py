"""Hand-made bad ``POST /animate`` bodies (test_serve_bad_input.py, and the fuzz run's hand-made part)."""

from __future__ import annotations

import json

from fake_model import POSES

ZERO = POSES["t_pose"]


def raw_pose(item: str, index: int = 0) -> bytes:
    """A body whose pose has the raw JSON text ``item`` at ``index`` (for NaN, 1e999, …)."""
    items = ["0.0"] * 72
    items[index] = item
    return ('{"pose": [' + ", ".join(items) + "]}").encode()


UNPROCESSABLE = {
    "nan": raw_pose("NaN"),
    "infinity": raw_pose("Infinity"),
    "minus_infinity": raw_pose("-Infinity", 5),
    "overflow_1e999": raw_pose("1e999"),
    "string_nan": raw_pose('"NaN"'),
    "string_number": raw_pose('"0.5"'),
    "boolean": raw_pose("true"),
    "null_item": raw_pose("null"),
    "out_of_range": raw_pose("7.0"),
    "pose_71": json.dumps({"pose": ZERO[:71]}).encode(),
    "pose_73": json.dumps({"pose": [*ZERO, 0.0]}).encode(),
    "pose_24x2": json.dumps({"pose": [[0.0, 0.0]] * 24}).encode(),
    "pose_23x3": json.dumps({"pose": [[0.0, 0.0, 0.0]] * 23}).encode(),
    "pose_missing": b"{}",
    "pose_object": b'{"pose": {"a": 1}}',
    "betas_11": json.dumps({"pose": ZERO, "betas": [0.0] * 11}).encode(),
    "beta_range": json.dumps({"pose": ZERO, "betas": [9.0]}).encode(),
    "transl_2": json.dumps({"pose": ZERO, "transl": [0.0, 0.0]}).encode(),
    "transl_inf": b'{"pose": ' + json.dumps(ZERO).encode() + b', "transl": [0, -1e400, 0]}',
    "unknown_key": json.dumps({"pose": ZERO, "colour": "red"}).encode(),
    "resolution_low": json.dumps({"pose": ZERO, "resolution": 8}).encode(),
    "resolution_huge": json.dumps({"pose": ZERO, "resolution": 10**9}).encode(),
    "resolution_fraction": json.dumps({"pose": ZERO, "resolution": 128.5}).encode(),
    "resolution_float_low": json.dumps({"pose": ZERO, "resolution": 16.0}).encode(),
    "resolution_float_overflow": b'{"pose": ' + json.dumps(ZERO).encode() + b', "resolution": 1e999}',
    "resolution_string": json.dumps({"pose": ZERO, "resolution": "128"}).encode(),
    "resolution_bool": json.dumps({"pose": ZERO, "resolution": True}).encode(),
    "normals_unknown": json.dumps({"pose": ZERO, "normals": "magic"}).encode(),
    "top_level_list": b"[1, 2, 3]",
    "top_level_string": b'"pose"',
    "top_level_null": b"null",
}
UNPARSABLE = {
    "truncated": b'{"pose": [0, 0,',
    "empty": b"",
    "not_json": b"pose=0,0,0",
    "bad_utf8": b'{"pose": "\xff\xfe"}',
    "deep_nesting": b"[" * 5000 + b"]" * 5000,
    "trailing_garbage": b'{"pose": []} xyz',
}
