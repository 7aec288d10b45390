"""The index of the least entry along the last axis, as two short reductions.

onnxruntime's CPU ArgMin is a scalar loop (about 0.7 ns per entry), while its ReduceMin is
vectorised: an arg-min over the 2048 body-fill anchors of a 1024-point chunk took 1.6 ms, as long
as the float64 distance product before it. Split into runs of `RUN` entries, the least entry is
the first least entry of the first run whose least entry is least: a ReduceMin over every entry
and ArgMins over the runs' minima and over one run only (0.45 ms for the same chunk). The index is
exactly `torch.argmin`'s (ties go to the first, in torch and in ONNX alike).
"""

import torch

RUN = 32  # entries per run: the fastest of 16, 32, 64 and 128 in onnxruntime on 2048 anchors


def first_argmin(values: torch.Tensor) -> torch.Tensor:
    """`values.argmin(-1)` (..., ) of values (..., M), ties to the first; M is padded with +inf
    to whole runs."""
    size = values.shape[-1]
    if size % RUN:
        values = torch.nn.functional.pad(values, (0, RUN - size % RUN), value=torch.inf)
    # (..., M / RUN, RUN). A reshape to a target of known length and an index, not unflatten and
    # squeeze: their traced graphs leave OpenVINO without the rank the ArgMins need
    runs = values.reshape(*values.shape[:-1], -1, RUN)
    run = runs.amin(-1).argmin(-1, keepdim=True)  # (..., 1): the first run holding the least
    chosen = torch.gather(runs, -2, run[..., None].expand_as(runs[..., :1, :]))[..., 0, :]
    return run.squeeze(-1) * RUN + chosen.argmin(-1)
