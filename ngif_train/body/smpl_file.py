"""Exact SMPL from a user's model file (`SMPL_*.npz`, or the official `.pkl` without chumpy).

SMPL files are licensed: ngif never ships one. The loader takes the template, joint regressor,
shape directions (first 10), pose correctives, skinning weights, kinematic tree and faces.
"""

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from ngif_train.body.body_model import BodyModel
from ngif_train.body.skeleton import SkeletonData
from ngif_train.body.smpl_tree import NUM_BETAS, NUM_JOINTS, PARENTS
from ngif_train.errors import DataError

_KEYS = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "kintree_table", "f")


class _ChumpyStub:
    """Stands in for chumpy arrays when unpickling: keeps the wrapped ndarray (`x` of the state)."""

    def __setstate__(self, state: Any) -> None:
        self.state = state

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        state = self.state if isinstance(self.state, dict) else {}
        for key in ("x", "a"):
            if isinstance(state.get(key), np.ndarray):
                return np.asarray(state[key], dtype=dtype)
        raise DataError("SMPL pickle: a chumpy object without array data")


class _SmplUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if module.split(".")[0] == "chumpy":
            return _ChumpyStub
        return super().find_class(module, name)


def _dense(x: Any) -> np.ndarray:
    return np.asarray(x.toarray() if hasattr(x, "toarray") else x, dtype=np.float64)


def read_smpl_arrays(path: Path) -> dict[str, np.ndarray]:
    """The model arrays of an SMPL .npz or .pkl file."""
    if not path.is_file():
        raise DataError(f"{path}: SMPL model file not found")
    try:
        if path.suffix == ".pkl":
            with open(path, "rb") as f:
                raw = _SmplUnpickler(f, encoding="latin1").load()
        else:
            with np.load(path, allow_pickle=False) as data:
                raw = {k: data[k] for k in data.files}
    except DataError:
        raise
    except Exception as exc:  # pickle/zip errors of a broken file
        raise DataError(f"{path}: not a readable SMPL model file ({exc})") from exc
    missing = [k for k in _KEYS if k not in raw]
    if missing:
        raise DataError(f"{path}: not an SMPL model (missing {', '.join(missing)})")
    out = {k: _dense(raw[k]) for k in _KEYS}
    out["f"] = out["f"].astype(np.int64)
    return out


def load_smpl(path: str | Path, betas: np.ndarray | None = None) -> BodyModel:
    """The SMPL body of `path` at shape `betas` (10,), canonical pose."""
    path = Path(path)
    a = read_smpl_arrays(path)
    n_v = a["v_template"].shape[0]
    b = np.zeros(NUM_BETAS) if betas is None else np.asarray(betas, dtype=np.float64)
    shapedirs = a["shapedirs"][:, :, :NUM_BETAS]
    if shapedirs.shape != (n_v, 3, NUM_BETAS) or a["J_regressor"].shape != (NUM_JOINTS, n_v):
        raise DataError(f"{path}: shapedirs/J_regressor shapes do not fit {n_v} vertices and 24 joints")
    parents = tuple(int(p) if p < 2**31 else -1 for p in a["kintree_table"][0].astype(np.int64))
    parents = (-1, *parents[1:])
    if parents != PARENTS:
        raise DataError(f"{path}: kinematic tree is not SMPL's")
    skeleton = SkeletonData(
        rest_joints=a["J_regressor"] @ a["v_template"],
        joint_dirs=np.einsum("jv,vck->jck", a["J_regressor"], shapedirs),
        parents=parents,
    )
    return BodyModel(
        name=f"smpl:{path.name}",
        betas=b,
        vertices=a["v_template"] + shapedirs @ b,
        faces=a["f"],
        weights=a["weights"],
        skeleton=skeleton,
        pose_dirs=a["posedirs"],
    )


__all__ = ["load_smpl", "read_smpl_arrays"]
