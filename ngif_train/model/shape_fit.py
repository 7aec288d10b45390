"""Quantities of the canonical body as linear functions of β, fitted over several body shapes.

A multi-shape model's priors (`anchor_prior`, `skinning_prior`) keep their canonical geometry as
x(β) = base + dirs · β. The mannequin's (like SMPL's) vertices are exactly linear in β, so the fit
over the training shapes is exact for its vertices and the best linear one for derived quantities
(capsule ends and radii). Components the shapes do not vary get no direction (minimum-norm least
squares): the model only follows the shape components it was trained on.
"""

import numpy as np

from ngif_train.body.smpl_tree import NUM_BETAS


def fit_linear_in_betas(betas: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares base (...) and directions (..., 10) with values[s] ≈ base + dirs @ betas[s]
    for shapes betas (S, 10) and values (S, ...)."""
    betas = np.asarray(betas, np.float64)
    if betas.ndim != 2 or betas.shape[1] != NUM_BETAS or len(betas) != len(values):
        raise ValueError(f"need betas (S, {NUM_BETAS}) and values (S, …), got {betas.shape}, {values.shape}")
    # About the shapes' mean, so that the minimum-norm solution leaves the base at the mean shape's
    # value rather than trading it against the directions.
    mean = betas.mean(0)
    design = betas - mean
    flat = np.asarray(values, np.float64).reshape(len(values), -1)
    centre = flat.mean(0)
    dirs = np.linalg.lstsq(design, flat - centre, rcond=None)[0]  # (10, K)
    base = centre - mean @ dirs
    shape = values.shape[1:]
    return base.reshape(shape), np.moveaxis(dirs.reshape(NUM_BETAS, *shape), 0, -1)
