"""Positional encoding with bounded frequencies: [x, sin(ωₖx), cos(ωₖx)], ωₖ = base·2^k, k < octaves.

The official code uses ωₖ = 2^k for k < 20 (up to 2^19 rad/m), far above what its samples can
resolve, so the top octaves alias. Here ωₖ starts at π rad/m (one period over the 2 m body box)
and the default f_CSDF stops at 32π rad/m (a 6 cm period), enough for cloth folds.
"""

import torch


class PositionalEncoding(torch.nn.Module):
    """Fixed sinusoidal features of 3-D points (no parameters)."""

    def __init__(self, octaves: int, base_frequency: float) -> None:
        super().__init__()
        frequencies = base_frequency * 2.0 ** torch.arange(octaves, dtype=torch.float32)
        self.register_buffer("frequencies", frequencies)
        # x @ scale = the angles: ωₖ I₃ side by side, so each angle is one product plus zeros (exact).
        # Derived, so not saved: checkpoints hold only `frequencies`.
        self.register_buffer("scale", torch.kron(frequencies[None], torch.eye(3)), persistent=False)

    @property
    def out_dim(self) -> int:
        return 3 + 6 * int(self.frequencies.numel())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(..., 3) → (..., 3 + 6·octaves); angles ordered octave-major (ω₀x, ω₀y, ω₀z, ω₁x, …)."""
        angles = x @ self.scale
        return torch.cat([x, torch.sin(angles), torch.cos(angles)], -1)
