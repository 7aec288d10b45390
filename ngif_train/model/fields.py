"""A neural field: positional encoding of a 3-D point, concatenated with conditioning, into an MLP."""

import torch

from ngif_train.model.config import ModelConfig, NetConfig
from ngif_train.model.encoding import PositionalEncoding
from ngif_train.model.mlp import MLP


class Field(torch.nn.Module):
    """f(x, c) = MLP([PE(x), c]) for points x (..., 3) and conditioning c (..., cond_dim)."""

    def __init__(self, net: NetConfig, model: ModelConfig, cond_dim: int, out_dim: int) -> None:
        super().__init__()
        self.encoding = PositionalEncoding(net.octaves, model.base_frequency)
        self.in_dim = self.encoding.out_dim + cond_dim
        self.mlp = MLP(self.in_dim, net.width, net.depth, out_dim, model.leaky_slope)

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.cat([self.encoding(x), cond], -1))
