"""The synthetic subject in one pose: the mannequin wearing a garment, scanned watertight."""

import numpy as np
import trimesh

from ngif_train.body.body_model import BodyModel
from ngif_train.synth.garment import DressStyle, dress_mesh
from ngif_train.synth.scan import COAT, union_scan
from ngif_train.synth.tight_garment import TightStyle, tight_garment

GARMENTS = ("dress", "tight", "none")


def scan_frame(
    body: BodyModel,
    parts: list[np.ndarray],
    pose: np.ndarray,
    transl: np.ndarray,
    garment: str,
    seed: int,
    coat: float = COAT,
) -> trimesh.Trimesh:
    """The watertight scan (trimesh) of `body` in one pose wearing `garment`, its parts coated
    `coat` metres (`ngif_train.synth.scan`)."""
    vertices, joints = body.pose(pose, transl)
    garments = []
    if garment == "dress":
        garments = [dress_mesh(vertices[0], body.weights, joints[0], pose, DressStyle(), seed)]
    elif garment == "tight":
        garments = tight_garment(vertices[0], body.weights, joints[0], pose, TightStyle(), seed)
    return union_scan(vertices[0], body.faces, parts, garments, coat)
