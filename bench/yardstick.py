"""The GEMM yardstick every benchmark prints, so figures compare across machines: a fixed workload of
8 products of 2048² float32 matrices in numpy (137 GFLOP), back to back, timed once after a warm-up
product. A speed goal is a ratio to it (e.g. p50 at 256³ / yardstick ≤ 1.0)."""

import time
from dataclasses import dataclass

import numpy as np

N = 2048
PRODUCTS = 8
GFLOP = PRODUCTS * 2 * N**3 / 1e9


@dataclass(frozen=True)
class Yardstick:
    """The workload's wall time on this machine."""

    seconds: float

    @property
    def gflops(self) -> float:
        return GFLOP / self.seconds

    def ratio(self, seconds: float) -> float:
        """``seconds`` in yardsticks."""
        return seconds / self.seconds

    def times(self, seconds: float) -> str:
        """``seconds`` as printed beside a figure: "0.87× the yardstick"."""
        return f"{self.ratio(seconds):.2f}× the yardstick"

    def __str__(self) -> str:
        return (
            f"GEMM yardstick: {PRODUCTS} products of {N}² float32 matrices (numpy, {GFLOP:.0f} GFLOP) "
            f"in {self.seconds:.2f} s = {self.gflops:.1f} GFLOP/s"
        )


def measure_yardstick() -> Yardstick:
    """Time the fixed workload (one product first, untimed, to load the BLAS and its threads)."""
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((N, N), np.float32), rng.standard_normal((N, N), np.float32)
    a @ b
    start = time.perf_counter()
    for _ in range(PRODUCTS):
        a @ b
    return Yardstick(time.perf_counter() - start)
