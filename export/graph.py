"""The serving graph: points + pose (+ betas, translation) → SDF, normals and posed joints, in torch.

One module wraps the trained Neural-GIF with the pose machinery (forward kinematics, un-posing)
so that one trace captures all of it. Inputs are unbatched, as the server sends them.
"""

import torch

from ngif_serve.engine.contract import OUTPUTS, SDF_ONLY_OUTPUTS
from ngif_train.model.neural_gif import NeuralGIF


class ServingGraph(torch.nn.Module):
    """points (N, 3), pose (72,), betas (10,), transl (3,) → sdf (N,), [normals (N, 3),] joints (24, 3)."""

    def __init__(self, model: NeuralGIF, *, normals: bool = True) -> None:
        super().__init__()
        self.model = model
        self.normals = normals

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(OUTPUTS) if self.normals else SDF_ONLY_OUTPUTS

    def forward(
        self, points: torch.Tensor, pose: torch.Tensor, betas: torch.Tensor, transl: torch.Tensor
    ) -> tuple[torch.Tensor, ...]:
        joints, _ = self.model.skeleton(pose[None], betas[None], transl[None])
        if not self.normals:
            return self.model.sdf(points, pose, betas, transl), joints[0]
        sdf, normals = self.model.sdf_and_normals(points, pose, betas, transl)
        return sdf, normals, joints[0]
