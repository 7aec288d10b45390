"""f_w as 24 part fields: one small MLP per joint reads the point in that joint's frame.

    logitⱼ = gⱼ(PE(Rⱼᵀ(p − Jⱼ))),   w = softmax(logit)

Each logit depends only on where the point sits relative to its own bone, so a body part keeps
its weight in any pose (a kicked leg is the same region of its bones' frames as a standing one),
where one global MLP of the posed point learns the training poses and extrapolates poorly. The
24 MLPs run as grouped 1×1 convolutions over all points (one group per joint), which trace to
one ONNX Conv per layer.
"""

import itertools
import math

import torch

from ngif_train.body.smpl_tree import NUM_JOINTS
from ngif_train.model.config import ModelConfig, NetConfig
from ngif_train.model.encoding import PositionalEncoding


class PartSkinning(torch.nn.Module):
    """Blend-weight logits (B, N, 24) of posed points from per-joint MLPs (`net` sizes each one)."""

    def __init__(self, net: NetConfig, model: ModelConfig) -> None:
        super().__init__()
        self.encoding = PositionalEncoding(net.octaves, model.base_frequency)
        dims = [self.encoding.out_dim] + [net.width] * net.depth + [1]
        self.weights = torch.nn.ParameterList()
        self.biases = torch.nn.ParameterList()
        for fan_in, fan_out in itertools.pairwise(dims):
            bound = 1.0 / math.sqrt(fan_in)  # torch.nn.Linear's default initialisation
            weight = torch.empty(NUM_JOINTS, fan_in, fan_out).uniform_(-bound, bound)
            bias = torch.empty(NUM_JOINTS, 1, fan_out).uniform_(-bound, bound)
            self.weights.append(torch.nn.Parameter(weight))
            self.biases.append(torch.nn.Parameter(bias))
        self.act = torch.nn.LeakyReLU(model.leaky_slope)

    def forward(self, local: torch.Tensor) -> torch.Tensor:
        """local (B, N, 24, 3): the points in each joint's frame → logits (B, N, 24).

        Runs channels-first, (1, 24·features, B·N), as grouped 1×1 convolutions (one group per
        joint): onnxruntime runs those as one GEMM per joint over all points, and the encoding is
        built in that layout, so no large tensor is transposed.
        """
        batch, count = local.shape[:2]
        x = local.reshape(batch * count, NUM_JOINTS * 3).transpose(0, 1).reshape(NUM_JOINTS, 1, 3, -1)
        angles = (self.encoding.frequencies[:, None, None] * x).reshape(NUM_JOINTS, -1, x.shape[-1])
        h = torch.cat([x[:, 0], torch.sin(angles), torch.cos(angles)], 1).reshape(1, -1, x.shape[-1])
        last = len(self.weights) - 1
        for i, (weight, bias) in enumerate(zip(self.weights, self.biases, strict=True)):
            kernel = weight.transpose(1, 2).reshape(-1, weight.shape[1], 1)  # (24·out, in, 1)
            h = torch.nn.functional.conv1d(h, kernel, bias.reshape(-1), groups=NUM_JOINTS)
            if i < last:
                h = self.act(h)
        return h[0].transpose(0, 1).reshape(batch, count, NUM_JOINTS)


def part_skinning_flops(net: NetConfig) -> int:
    """Multiply-add FLOPs per point of the 24 part MLPs (2 per MAC)."""
    in_dim = 3 + 6 * net.octaves
    return 2 * NUM_JOINTS * (in_dim * net.width + (net.depth - 1) * net.width * net.width + net.width)
