"""`ngif-data`: build a synthetic subject or a shape set, prepare training samples, convert datasets,
render PNGs."""

import argparse
import sys
from pathlib import Path

import numpy as np

from ngif_train.cli_errors import run_cli
from ngif_train.errors import UsageError
from ngif_train.synth.motions import MOTIONS, OOD_MOTIONS, TEST_MOTIONS, TRAIN_MOTIONS
from ngif_train.synth.scan import COAT
from ngif_train.synth.subject import GARMENTS


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ngif-data", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    def synth_args(s: argparse.ArgumentParser) -> None:
        s.add_argument("--out", type=Path, required=True, help="subject directory to write (or complete)")
        s.add_argument(
            "--motions",
            nargs="+",
            choices=sorted(MOTIONS),
            metavar="NAME",
            help=f"library motions to include (default: all {len(MOTIONS)}: {len(TRAIN_MOTIONS)} to train, "
            f"{len(TEST_MOTIONS)} held out, out of distribution: {', '.join(OOD_MOTIONS)})",
        )
        s.add_argument(
            "--frames",
            type=int,
            help="frames per motion (default: each motion's own count, 8 to 20)",
        )
        s.add_argument(
            "--poses",
            type=Path,
            metavar="FILE.npz",
            help="take poses from a file instead: poses (N,72), optional trans (N,3), betas; "
            "AMASS names accepted; the sequence becomes the held-out motion named after the file",
        )
        s.add_argument(
            "--garment",
            choices=GARMENTS,
            default="dress",
            help="what the subject wears: a loose dress (default), tight shirt and shorts, or none",
        )
        s.add_argument(
            "--betas", type=float, nargs=10, metavar="B", help="body shape (10 values; default zeros)"
        )
        s.add_argument("--seed", type=int, default=0, help="garment seed (fold phase; default 0)")
        s.add_argument(
            "--coat",
            type=float,
            default=1000 * COAT,
            metavar="MM",
            help=f"grow each body part this much before the union, fusing the slits between the "
            f"mannequin's parts (default {1000 * COAT:g}; 0: the parts as they are)",
        )

    def worker_args(s: argparse.ArgumentParser) -> None:
        s.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
        s.add_argument("--quiet", action="store_true", help="no progress bar")

    s = sub.add_parser("synth", help="write a synthetic clothed subject (scans + SMPL parameters)")
    synth_args(s)
    worker_args(s)

    s = sub.add_parser("prepare", help="write training samples for every frame of a subject")
    s.add_argument("subject", type=Path, help="subject directory (docs/data.md)")
    s.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    worker_args(s)

    s = sub.add_parser("build", help="synth then prepare: the default training set in one step")
    synth_args(s)
    worker_args(s)

    s = sub.add_parser(
        "build-shapes",
        help="build a shape set for a multi-shape model: one subject per body shape, and a manifest",
    )
    s.add_argument("--out", type=Path, required=True, help="shape-set directory to write (or complete)")
    s.add_argument(
        "--garment", choices=GARMENTS, default="none", help="what every shape wears (default: none)"
    )
    s.add_argument(
        "--frames", type=int, help="frames per training motion (default: each motion's own count, 8 to 20)"
    )
    s.add_argument(
        "--test-frames", type=int, default=4, help="frames per held-out motion of the test shapes (default 4)"
    )
    s.add_argument(
        "--coat",
        type=float,
        default=1000 * COAT,
        metavar="MM",
        help=f"as for build (default {1000 * COAT:g})",
    )
    worker_args(s)

    s = sub.add_parser("render", help="render frames of a subject or mesh files to one PNG (front and side)")
    s.add_argument("--subject", type=Path, help="subject directory whose scans to render")
    s.add_argument("--frames", nargs="+", default=[], metavar="ID", help="frame ids of --subject to render")
    s.add_argument("--mesh", nargs="+", type=Path, default=[], metavar="FILE", help="mesh files to render")
    s.add_argument("--views", nargs="+", default=["front", "side"], help="views (default: front side)")
    s.add_argument("--out", type=Path, required=True, help="PNG file to write")

    s = sub.add_parser("convert-clothseq", help="convert one ClothSeq style directory to a subject")
    s.add_argument("style_dir", type=Path, help="{Style}/ with scans/*.obj and smpl_registrations.npz")
    s.add_argument("--out", type=Path, required=True, help="subject directory to write")
    s.add_argument("--smpl-model", type=Path, help="SMPL model file (.npz/.pkl) for the exact body")
    s.add_argument(
        "--test-fraction", type=float, default=0.2, help="held-out tail of the sequence (default 0.2)"
    )
    return p


def _synth(args: argparse.Namespace) -> None:
    from ngif_train.data.synthesize import synthesize_subject

    if args.frames is not None and args.frames < 1:
        raise UsageError("--frames must be at least 1")
    if args.betas and not np.isfinite(args.betas).all():
        raise UsageError("--betas must be finite numbers")
    _check_coat(args.coat)
    r = synthesize_subject(
        args.out,
        motions=tuple(args.motions) if args.motions else None,
        frames_per_motion=args.frames,
        garment=args.garment,
        betas=np.asarray(args.betas) if args.betas else None,
        poses_file=args.poses,
        seed=args.seed,
        coat=args.coat / 1000,
        workers=args.workers,
        progress=not args.quiet,
    )
    print(f"synth: {args.out}: {r.frames} frames, {r.written} written, {r.seconds:.1f} s")


def _check_coat(mm: float) -> None:
    if not 0 <= mm <= 10:
        raise UsageError(f"--coat must be between 0 and 10 mm, got {mm:g}")


def _prepare(subject: Path, seed: int, workers: int, quiet: bool) -> None:
    from ngif_train.data.prepare import prepare_subject

    r = prepare_subject(subject, seed=seed, workers=workers, progress=not quiet)
    print(
        f"prepare: {subject}: {r.frames} frames, {r.written} written, "
        f"{r.samples_per_frame} samples per frame, "
        f"{r.seconds:.1f} s"
    )


def _build_shapes(args: argparse.Namespace) -> None:
    from ngif_train.data.shape_set import build_shape_set, default_shapes

    if (args.frames is not None and args.frames < 1) or args.test_frames < 1:
        raise UsageError("--frames and --test-frames must be at least 1")
    _check_coat(args.coat)
    r = build_shape_set(
        args.out,
        default_shapes(),
        garment=args.garment,
        frames=args.frames,
        test_frames=args.test_frames,
        coat=args.coat / 1000,
        workers=args.workers,
        progress=not args.quiet,
    )
    print(
        f"build-shapes: {args.out}: {r.shapes} shapes, {r.train_frames} training frames, "
        f"{r.test_frames} test frames, {r.seconds:.1f} s"
    )


def _render(args: argparse.Namespace) -> None:
    from ngif_train.data.layout import SubjectDir, read_mesh
    from ngif_train.viz.render import render_views

    meshes, titles = [], []
    if args.frames and not args.subject:
        raise UsageError("--frames needs --subject")
    for frame in args.frames:
        meshes.append(SubjectDir(args.subject).read_scan(frame))
        titles.append(frame)
    for path in args.mesh:
        meshes.append(read_mesh(path))
        titles.append(path.name)
    if not meshes:
        raise UsageError("nothing to render: give --subject with --frames, or --mesh")
    render_views(meshes, args.out, views=tuple(args.views), titles=titles)
    print(f"render: wrote {args.out}")


def _main() -> None:
    args = _parser().parse_args()
    if args.command == "synth":
        _synth(args)
    elif args.command == "prepare":
        _prepare(args.subject, args.seed, args.workers, args.quiet)
    elif args.command == "build":
        _synth(args)
        _prepare(args.out, 0, args.workers, args.quiet)
    elif args.command == "build-shapes":
        _build_shapes(args)
    elif args.command == "render":
        _render(args)
    elif args.command == "convert-clothseq":
        from ngif_train.data.convert import convert_clothseq

        s = convert_clothseq(
            args.style_dir, args.out, smpl_model=args.smpl_model, test_fraction=args.test_fraction
        )
        print(f"convert-clothseq: wrote {s.root}")


def main() -> None:
    """Console entry point."""
    sys.exit(run_cli("ngif-data", _main))
