"""`ngif-export CKPT OUT.onnx`: the whole trained model in one standard-ONNX graph, verified."""

import argparse
import sys
from pathlib import Path

import numpy as np

from ngif_train.cli_errors import run_cli
from ngif_train.errors import UsageError


def _parser() -> argparse.ArgumentParser:
    from ngif_export.onnx_export import DEFAULT_OPSET

    p = argparse.ArgumentParser(
        prog="ngif-export",
        description="Trace a trained ngif checkpoint (networks, forward kinematics, un-posing) into one "
        "ONNX graph: points (N,3) + pose (72) + betas (10) + transl (3) → sdf (N), normals (N,3), "
        "joints (24,3). The file is verified against the torch model before it is written.",
    )
    p.add_argument("checkpoint", type=Path, help="checkpoint written by ngif-train (ckpt.pt)")
    p.add_argument("out", type=Path, help="the .onnx file to write (atomically)")
    p.add_argument("--opset", type=int, default=DEFAULT_OPSET, help=f"ONNX opset (default {DEFAULT_OPSET})")
    p.add_argument(
        "--sdf-only",
        action="store_true",
        help="export without the normal network (outputs sdf and joints only)",
    )
    p.add_argument(
        "--triton",
        type=Path,
        metavar="DIR",
        help="also write a Triton model repository: DIR/ngif/config.pbtxt, DIR/ngif/1/model.onnx",
    )
    p.add_argument(
        "--parity-points",
        type=int,
        default=10_000,
        help="random points per test pose for the parity check (default 10000)",
    )
    return p


def _main() -> None:
    args = _parser().parse_args()
    from ngif_export.onnx_export import export_graph
    from ngif_export.parity import NORMAL_BAND, check_parity
    from ngif_train.model.checkpoint import load_checkpoint

    if args.out.suffix != ".onnx":
        raise UsageError(f"{args.out}: the output must be an .onnx file")
    checkpoint = load_checkpoint(args.checkpoint)
    normals = not args.sdf_only
    if normals and checkpoint.model.normal_net is None:
        print(f"{args.checkpoint}: no normal network (an ablation without f_norm): exporting SDF only")
        normals = False
    reports = []

    def check(tmp: Path) -> None:
        reports.append(check_parity(tmp, checkpoint, points_per_pose=args.parity_points))

    result = export_graph(
        checkpoint, args.checkpoint, args.out, opset=args.opset, normals=normals, check=check
    )
    parity = reports[0]
    print(f"wrote {result.path} ({result.size_bytes / 1e6:.2f} MB, opset {result.opset})")
    print("  inputs:  points [N,3], pose [72], betas [10], transl [3]")
    print(f"  outputs: {', '.join(result.outputs)}")
    names = ", ".join(op.split("::")[1] for op in result.ops)
    print(f"  ops: {len(result.ops)} kinds, all standard ONNX ({names})")
    angle = "n/a" if parity.max_normal_angle_deg is None else f"{parity.max_normal_angle_deg:.4f}°"
    print(
        f"  parity vs torch on {parity.poses} poses × {parity.points_per_pose} points: "
        f"max |Δsdf| {parity.max_sdf_error:.2e} m, max normal angle {angle} "
        f"(over the {parity.normals_compared} points within {NORMAL_BAND * 100:.0f} cm of the surface; "
        f"{np.mean(list(parity.ill_conditioned.values())):.1%} ill-conditioned points: finiteness only)"
    )
    if args.triton:
        from ngif_export.triton import write_repository

        print(f"  triton repository: {write_repository(args.out, args.triton)}")


def main() -> None:
    """Console entry point."""
    sys.exit(run_cli("ngif-export", _main))
