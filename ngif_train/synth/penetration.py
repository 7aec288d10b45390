"""How deep the mannequin's parts pass into each other in a pose: the test for poses no body takes.

The mannequin is a union of closed parts (`body_parts`) that overlap a little where neighbours
join. A pose that pushes a part into another that is neither its parent, child nor grandparent
in the joint tree (a forearm into the head, one thigh into the other) gives a scan that is the
union of interpenetrating parts, which no body makes. `penetration` measures the deepest such
reach; the rest pose's own is `REST_OVERLAP` (the two thighs, which touch at the crotch).
"""

import igl
import numpy as np

from ngif_train.body.body_model import BodyModel
from ngif_train.body.parts import body_parts
from ngif_train.body.smpl_tree import NUM_JOINTS, PARENTS

REST_OVERLAP = 0.020  # m: the thighs' overlap in the rest pose, measured by `penetration`


def _ancestors(joint: int, generations: int) -> set[int]:
    out = set()
    while generations > 0 and PARENTS[joint] >= 0:
        joint = PARENTS[joint]
        out.add(joint)
        generations -= 1
    return out


def _related(a: int, b: int) -> bool:
    """Whether joints a and b are the same, or one is the other's parent or grandparent."""
    return a == b or a in _ancestors(b, 2) or b in _ancestors(a, 2)


def part_joints(body: BodyModel) -> tuple[list[np.ndarray], np.ndarray]:
    """The body's closed parts (face index sets) and the joint (P,) that skins each most."""
    parts = body_parts(body.faces)
    joints = np.array(
        [
            np.bincount(body.weights[np.unique(body.faces[f])].argmax(1), minlength=NUM_JOINTS).argmax()
            for f in parts
        ]
    )
    return parts, joints


def penetration(body: BodyModel, pose: np.ndarray) -> tuple[float, tuple[int, int]]:
    """The deepest reach (m) of one part's vertices into an unrelated part in a pose (72,), and
    the two parts' joints (the one reaching in, the one reached into); 0 where none reaches in."""
    vertices = body.pose(pose)[0][0]
    parts, joints = part_joints(body)
    part_vertices = [np.unique(body.faces[f]) for f in parts]
    deepest, pair = 0.0, (-1, -1)
    for b, faces in enumerate(parts):
        others = [a for a in range(len(parts)) if not _related(joints[a], joints[b])]
        if not others:
            continue
        index = np.concatenate([part_vertices[a] for a in others])
        owner = np.concatenate([np.full(len(part_vertices[a]), a) for a in others])
        depth = -igl.signed_distance(vertices[index], vertices, body.faces[faces])[0]
        k = int(depth.argmax())
        if depth[k] > deepest:
            deepest, pair = float(depth[k]), (int(joints[owner[k]]), int(joints[b]))
    return deepest, pair
