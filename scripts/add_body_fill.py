"""Give a trained checkpoint the query-time body fill (docs/model.md), its weights unchanged.

    python scripts/add_body_fill.py IN.pt OUT.pt --data data/tight [--anchors 2048 --margin 0.015 --cone 1]
    python scripts/add_body_fill.py IN.pt OUT.pt --data data/shapes      # a multi-shape model

The fill is a bound applied at query time only (training fits the networks' own SDF), so a model
trained without it gets exactly what the same training with it would give: its config gains
`model.body_fill`, and the fill's anchors are chosen on the subject's body (`--data`'s body.npz),
or, for a multi-shape model, fitted linearly in β over its training bodies (`--data` as for
ngif-train: the subject directories, or the shape set).
"""

import argparse
import dataclasses
import sys
from pathlib import Path

from ngif_train.cli_errors import run_cli
from ngif_train.data.layout import SubjectDir
from ngif_train.data.shape_set import training_dirs
from ngif_train.errors import NgifError
from ngif_train.model.checkpoint import load_checkpoint, save_checkpoint
from ngif_train.model.config import BodyFillConfig, ModelConfig, from_dict, to_dict
from ngif_train.model.neural_gif import NeuralGIF


def _main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--data", type=Path, nargs="+", required=True, help="the data the model trained on")
    defaults = BodyFillConfig()
    for name in ("anchors", "margin", "cone"):
        p.add_argument(f"--{name}", type=type(getattr(defaults, name)), default=getattr(defaults, name))
    p.add_argument("--pose-burial", action="store_true", help="drop anchors a pose buries in another part")
    args = p.parse_args()
    fill = BodyFillConfig(
        anchors=args.anchors, margin=args.margin, cone=args.cone, pose_burial=args.pose_burial
    )
    ckpt = load_checkpoint(args.checkpoint)
    if ckpt.training is not None:
        raise NgifError(f"{args.checkpoint}: a training checkpoint; give the finished model.pt")
    bodies = [SubjectDir(d).read_body() for d in training_dirs(args.data)]
    config = dict(ckpt.config, model=dict(ckpt.config["model"], body_fill=dataclasses.asdict(fill)))
    model_config = from_dict(ModelConfig, config["model"], "config.model")
    model = NeuralGIF(model_config, ckpt.model.skeleton.data())
    weights = {k: v for k, v in ckpt.model.state_dict().items() if not k.startswith("body_fill.")}
    missing, unexpected = model.load_state_dict(weights, strict=False)  # a fill there is replaced
    if unexpected or any(not k.startswith("body_fill.") for k in missing):
        raise NgifError(f"{args.checkpoint}: its networks do not match its config")
    assert model.body_fill is not None
    if model_config.betas_input:
        model.body_fill.set_shapes(bodies)
    elif len(bodies) == 1:
        model.body_fill.set_body(bodies[0].vertices, bodies[0].faces, bodies[0].weights)
    else:
        raise NgifError(f"{len(bodies)} bodies in --data: a single-shape model trained on one")
    save_checkpoint(args.out, model.eval(), dict(config, model=to_dict(model_config)), ckpt.info)
    print(f"{args.out}: body fill {fill}")


if __name__ == "__main__":
    sys.exit(run_cli("add_body_fill", _main))
