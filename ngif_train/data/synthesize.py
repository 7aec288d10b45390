"""`ngif-data synth`: a synthetic subject written as a subject directory (docs/data.md).

Deterministic in (poses, betas, translations, garment, seed). Frames come from the motion
library (TRAIN_MOTIONS, TEST_MOTIONS and OOD_MOTIONS: whole sequences held out) or from a pose file;
each frame's watertight scan is `ngif_train.synth.subject.scan_frame`.
"""

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ngif_train import __version__
from ngif_train.body.body_model import BodyModel
from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.parts import body_parts
from ngif_train.data.layout import Split, SubjectDir, SubjectParams
from ngif_train.data.pose_file import read_pose_file
from ngif_train.errors import DataError, UsageError
from ngif_train.parallel import complete_frames
from ngif_train.synth.motions import MOTIONS, OOD_MOTIONS, TEST_MOTIONS, TRAIN_MOTIONS, motion_frames
from ngif_train.synth.scan import COAT
from ngif_train.synth.subject import GARMENTS, scan_frame


@dataclass(frozen=True)
class SynthReport:
    """What a synth run did."""

    frames: int
    written: int
    seconds: float


def frame_params(
    motions: tuple[str, ...],
    frames_per_motion: int | None,
    body: BodyModel,
    share: tuple[int, int] | None = None,
) -> tuple[SubjectParams, Split]:
    """Parameters of every frame of the named library motions (each with its own frame count
    unless `frames_per_motion` is given), and the library's split. `share` = (k, n) keeps every
    n-th frame of the motions' frames in order from the k-th: share k of n subjects dealt them."""
    ids, labels, poses, trans = [], [], [], []
    for name in motions:
        p, t = motion_frames(name, body.skeleton, body.betas, frames_per_motion)
        ids += [f"{name}_{k:03d}" for k in range(len(p))]
        labels += [name] * len(p)
        poses.append(p)
        trans.append(t)
    keep = np.arange(len(ids))
    if share is not None:
        keep = keep[share[0] :: share[1]]
    params = SubjectParams(
        tuple(ids[i] for i in keep),
        tuple(labels[i] for i in keep),
        np.concatenate(poses)[keep],
        np.tile(body.betas, (len(keep), 1)),
        np.concatenate(trans)[keep],
    )
    held = set(params.motions)
    split = Split(
        train=tuple(m for m in motions if m in TRAIN_MOTIONS and m in held),
        test=tuple(m for m in motions if m in TEST_MOTIONS and m in held),
        ood=tuple(m for m in motions if m in OOD_MOTIONS and m in held),
    )
    return params, split


_WORKER: dict = {}


def _init_worker(root: str, garment: str, seed: int, coat: float) -> None:
    torch.set_num_threads(1)
    subject = SubjectDir(root)
    body = subject.read_body()
    _WORKER.update(
        subject=subject,
        body=body,
        parts=body_parts(body.faces),
        params=subject.read_params(),
        garment=garment,
        seed=seed,
        coat=coat,
    )


def _synth_one(frame_id: str) -> str:
    w = _WORKER
    i = w["params"].index(frame_id)
    mesh = scan_frame(
        w["body"], w["parts"], w["params"].poses[i], w["params"].trans[i], w["garment"], w["seed"], w["coat"]
    )
    w["subject"].write_scan(frame_id, mesh)
    return frame_id


def _check_same_subject(
    subject: SubjectDir, params: SubjectParams, garment: str, seed: int, coat: float
) -> None:
    """Refuse to mix two subjects in one directory: a rerun may only complete the same one, or add
    frames to it (every frame already there kept, with the same pose: a grown motion library)."""
    if not subject.params_path.is_file():
        return
    old = subject.read_params()
    meta = subject.read_meta() if subject.meta_path.is_file() else {}
    new = {frame: i for i, frame in enumerate(params.frame_ids)}
    kept = [new.get(frame, -1) for frame in old.frame_ids]
    same = (
        -1 not in kept
        and np.allclose(old.poses, params.poses[kept])
        and np.allclose(old.trans, params.trans[kept])
        and np.allclose(old.betas, params.betas[kept])
        and meta.get("garment", garment) == garment
        and meta.get("seed", seed) == seed
        and meta.get("coat_mm", 0.0) == round(1000 * coat, 6)
    )
    if not same:
        raise DataError(
            f"{subject.root}: holds a different subject (other frames, garment, seed or coat); "
            "choose a new --out directory"
        )


def synthesize_subject(
    root: str | Path,
    *,
    motions: tuple[str, ...] | None = None,
    frames_per_motion: int | None = None,
    garment: str = "dress",
    betas: np.ndarray | None = None,
    poses_file: str | Path | None = None,
    share: tuple[int, int] | None = None,
    seed: int = 0,
    coat: float = COAT,
    workers: int = 2,
    progress: bool = True,
) -> SynthReport:
    """Write (or complete) a synthetic subject under `root`; frames already written are kept.
    `share` = (k, n): only the k-th of n shares of the library motions' frames (`frame_params`);
    `coat`: metres each body part grows before the union (`ngif_train.synth.scan`)."""
    if garment not in GARMENTS:
        raise UsageError(f"unknown garment {garment!r}; choose from {', '.join(GARMENTS)}")
    start = time.perf_counter()
    subject = SubjectDir(root)
    if poses_file is not None:
        pf = read_pose_file(Path(poses_file))
        body = load_mannequin(pf.betas if betas is None else betas)
        n = len(pf.poses)
        ids = tuple(f"{pf.name}_{k:04d}" for k in range(n))
        params = SubjectParams(ids, (pf.name,) * n, pf.poses, np.tile(body.betas, (n, 1)), pf.trans)
        split = Split(train=(), test=(pf.name,))
    else:
        names = motions or TRAIN_MOTIONS + TEST_MOTIONS + OOD_MOTIONS
        unknown = [m for m in names if m not in MOTIONS]
        if unknown:
            raise UsageError(f"unknown motion(s) {', '.join(unknown)}; known: {', '.join(MOTIONS)}")
        body = load_mannequin(betas)
        params, split = frame_params(tuple(names), frames_per_motion, body, share)
    _check_same_subject(subject, params, garment, seed, coat)
    subject.write_body(body)
    subject.write_params(params)
    subject.write_split(split)
    subject.write_meta(
        {
            "name": subject.root.name,
            "ngif_version": __version__,
            "body": body.name,
            "garment": garment,
            "seed": seed,
            "coat_mm": round(1000 * coat, 6),
            "source": str(poses_file) if poses_file else "motion library",
            "frames": len(params),
        }
    )
    written = complete_frames(
        _synth_one,
        params.frame_ids,
        subject.scan_path,
        workers=workers,
        desc="synth",
        initializer=_init_worker,
        initargs=(str(subject.root), garment, seed, coat),
        progress=progress,
    )
    return SynthReport(frames=len(params), written=written, seconds=time.perf_counter() - start)
