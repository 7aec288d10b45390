"""The body shapes a model was trained on (``ngif.betas_range``) and the betas that lie outside them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

# Betas are in standard deviations of the SMPL shape space: a component more than 0.001 σ beyond
# the trained range counts as outside (float32 round-off and JSON printing stay well within it).
TOLERANCE = 1e-3


@dataclass(frozen=True)
class BetasRange:
    """Per-component [low, high] of the training betas (10 components, low ≤ high)."""

    low: tuple[float, ...]
    high: tuple[float, ...]

    def outside(self, betas: Sequence[float]) -> list[int]:
        """The components of ``betas`` (10) more than ``TOLERANCE`` beyond the range."""
        bounds = zip(betas, self.low, self.high, strict=True)
        return [i for i, (b, lo, hi) in enumerate(bounds) if not lo - TOLERANCE <= b <= hi + TOLERANCE]
