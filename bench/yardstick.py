"""The GEMM yardstick every benchmark prints, so figures compare across machines."""

import time

import numpy as np


def gemm_yardstick(n: int = 2048, repeats: int = 5) -> tuple[float, float]:
    """Best time (s) of an n×n float32 matrix product in numpy, and its GFLOP/s."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((n, n), np.float32), rng.standard_normal((n, n), np.float32)
    a @ b
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - start)
    return best, 2 * n**3 / best / 1e9


def yardstick_line(n: int = 2048) -> str:
    """One printable line with the yardstick's figures."""
    seconds, gflops = gemm_yardstick(n)
    return f"GEMM yardstick: {n}³ float32 matmul (numpy) best {seconds * 1e3:.1f} ms = {gflops:.1f} GFLOP/s"
