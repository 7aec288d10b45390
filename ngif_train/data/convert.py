"""Converters from released datasets to the ngif subject layout (docs/data.md).

ClothSeq (Tiwari et al.): `{Style}/scans/*.obj` with `{Style}/smpl_registrations.npz` holding
`betas` (10,) or (F, 10), `thetas` (F, 72), `trans` (F, 3) and `frames` (F,), the scan names.
"""

from pathlib import Path

import numpy as np

from ngif_train.body.body_model import BodyModel
from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.smpl_file import load_smpl
from ngif_train.body.smpl_tree import NUM_BETAS
from ngif_train.data.layout import Split, SubjectDir, SubjectParams, read_mesh, read_npz
from ngif_train.errors import DataError


def convert_clothseq(
    style_dir: str | Path,
    out: str | Path,
    *,
    smpl_model: str | Path | None = None,
    test_fraction: float = 0.2,
) -> SubjectDir:
    """Write a subject from one ClothSeq style directory.

    The last `test_fraction` of the sequence becomes the held-out motion "test", the rest "train"
    (ClothSeq has one sequence per style). Without `smpl_model` the body is the default mannequin at
    the sequence's betas, an approximation of the SMPL body the registrations were fitted with.
    """
    style = Path(style_dir)
    reg = style / "smpl_registrations.npz"
    a = read_npz(reg, ("betas", "thetas", "trans", "frames"))
    thetas, trans = np.asarray(a["thetas"], float), np.asarray(a["trans"], float)
    frames = [Path(str(f)).stem for f in np.asarray(a["frames"]).reshape(-1)]
    n = len(frames)
    betas = np.asarray(a["betas"], float)
    betas = np.tile(betas.reshape(-1)[:NUM_BETAS], (n, 1)) if betas.ndim == 1 else betas[:, :NUM_BETAS]
    scans = {p.stem: p for p in (style / "scans").glob("*.obj")}
    missing = [f for f in frames if f not in scans]
    if missing:
        raise DataError(
            f"{style / 'scans' / (missing[0] + '.obj')}: scan of frame {missing[0]} not found "
            f"({len(missing)} of {n} frames missing)"
        )
    n_test = max(1, round(n * test_fraction)) if n > 1 else 0
    motions = ("train",) * (n - n_test) + ("test",) * n_test
    params = SubjectParams(tuple(frames), motions, thetas, betas, trans)
    subject = SubjectDir(out)
    subject.write_params(params)  # validates shapes, counts and finiteness first
    body: BodyModel = load_smpl(smpl_model, betas[0]) if smpl_model else load_mannequin(betas[0])
    subject.write_body(body)
    subject.write_split(Split(train=("train",), test=("test",)))
    subject.write_meta({"name": style.name, "source": f"ClothSeq {style}", "body": body.name, "frames": n})
    for frame in frames:
        if not subject.scan_path(frame).is_file():
            subject.write_scan(frame, read_mesh(scans[frame]))
    return subject
