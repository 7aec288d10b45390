"""The one MLP template of all Neural-GIF networks (as the official code): LeakyReLU, residual
hidden layers, no input skip."""

import torch


class MLP(torch.nn.Module):
    """in → width, then depth−1 residual width → width layers, then → out (linear)."""

    def __init__(self, in_dim: int, width: int, depth: int, out_dim: int, leaky_slope: float) -> None:
        super().__init__()
        self.inp = torch.nn.Linear(in_dim, width)
        self.hidden = torch.nn.ModuleList(torch.nn.Linear(width, width) for _ in range(depth - 1))
        self.out = torch.nn.Linear(width, out_dim)
        self.act = torch.nn.LeakyReLU(leaky_slope)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # Rows as one (M, C) matrix: ONNX export then writes each layer as one Gemm with its bias,
        # which onnxruntime fuses with the activation (a batched MatMul keeps separate Adds).
        h = self.act(self.inp(x.reshape(-1, x.shape[-1])))
        for layer in self.hidden:
            h = h + self.act(layer(h))
        return self.out(h).reshape(*x.shape[:-1], -1)

    def zero_output(self) -> "MLP":
        """Start at exactly zero output (displacement fields begin as the identity)."""
        torch.nn.init.zeros_(self.out.weight)
        torch.nn.init.zeros_(self.out.bias)
        return self


def mlp_flops(in_dim: int, width: int, depth: int, out_dim: int) -> int:
    """Multiply-add FLOPs per input row of `MLP(in_dim, width, depth, out_dim)` (2 per MAC)."""
    return 2 * (in_dim * width + (depth - 1) * width * width + width * out_dim)
