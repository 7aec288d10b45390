"""A seconds-long training config for tests: every stage, tiny networks; not for quality."""

from dataclasses import replace

from ngif_train.model.config import ModelConfig, NetConfig
from ngif_train.training.config import RunConfig, TrainConfig, default_stages


def smoke_config(
    steps: tuple[int, int, int, int] = (20, 60, 40, 20), checkpoint_every: int = 20
) -> RunConfig:
    """Every stage for `steps` steps, with tiny networks and small batches."""
    tiny = NetConfig(width=32, depth=2, octaves=2)
    stages = tuple(
        replace(stage, steps=n, lr=2e-3, lr_final=2e-4)
        for stage, n in zip(default_stages(), steps, strict=True)
    )
    return RunConfig(
        model=ModelConfig(
            skinning=tiny, displacement=tiny, sdf=NetConfig(width=64, depth=3, octaves=4), normals=tiny
        ),
        train=TrainConfig(
            frames_per_step=2,
            points_per_frame=256,
            surface_points_per_frame=64,
            body_points_per_frame=128,
            box_points_per_frame=64,
            box_samples=1024,
            checkpoint_every=checkpoint_every,
            log_every=5,
            stages=stages,
        ),
    )
