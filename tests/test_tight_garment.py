"""The tight shirt and shorts: watertight scans, covering and hugging the body, not skinned, seeded."""

import igl
import numpy as np
import pytest
import torch
import trimesh

from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.parts import body_parts
from ngif_train.body.skeleton import Skeleton
from ngif_train.body.skinning import skin_points
from ngif_train.body.smpl_tree import JOINT_NAMES
from ngif_train.synth.scan import union_scan
from ngif_train.synth.tight_garment import TightStyle, tight_garment

_J = {name: i for i, name in enumerate(JOINT_NAMES)}
_DOWN = 1.25  # shoulder z rotation from the T-pose to the arms beside the body


def _pose(**rotations: tuple[float, float, float]) -> np.ndarray:
    pose = np.zeros((24, 3))
    for joint, rotvec in rotations.items():
        pose[_J[joint]] = rotvec
    return pose.reshape(72)


POSES = {
    "rest": _pose(),
    "walk": _pose(
        left_hip=(-0.5, 0, 0),
        right_hip=(0.35, 0, 0),
        left_knee=(0.3, 0, 0),
        right_knee=(0.8, 0, 0),
        left_shoulder=(0, 0.3, -_DOWN),
        right_shoulder=(0, 0.3, _DOWN),
        left_elbow=(0, -0.6, 0),
        right_elbow=(0, 0.9, 0),
        spine2=(0.05, -0.1, 0),
    ),
    "arms_up": _pose(left_shoulder=(0, 0, 1.3), right_shoulder=(0, 0, -1.3), spine3=(-0.1, 0, 0)),
}
SQUAT = _pose(
    left_hip=(-1.3, 0, 0.1),
    right_hip=(-1.3, 0, -0.1),
    left_knee=(1.9, 0, 0),
    right_knee=(1.9, 0, 0),
    spine1=(0.3, 0, 0),
    left_shoulder=(0, -1.4, 0),
    right_shoulder=(0, 1.4, 0),
)


@pytest.fixture(scope="module")
def body():
    return load_mannequin()


def _distance(points: np.ndarray, mesh: trimesh.Trimesh) -> np.ndarray:
    d2, _, _ = igl.point_mesh_squared_distance(points, mesh.vertices, mesh.faces.astype(np.int64))
    return np.sqrt(d2)


def _regions(body, points: np.ndarray, posed: np.ndarray) -> dict[str, np.ndarray]:
    """Masks of points near the torso (away from the arms) and near the upper thighs (the shorts' legs)."""
    _, nearest = trimesh.proximity.ProximityQuery(trimesh.Trimesh(posed, body.faces, process=False)).vertex(
        points
    )
    w, rest = body.weights[nearest], body.vertices[nearest]
    torso = w[:, [_J["pelvis"], _J["spine1"], _J["spine3"]]].sum(1) > 0.5
    thigh = np.zeros(len(points), bool)
    joints = body.rest_joints()
    for side in ("left", "right"):
        hip, knee = joints[_J[f"{side}_hip"]], joints[_J[f"{side}_knee"]]
        t = (rest - hip) @ (knee - hip) / np.sum((knee - hip) ** 2)
        thigh |= (w[:, _J[f"{side}_hip"]] > 0.5) & (t > 0.05) & (t < 0.4)
    return {"torso": torso & (np.abs(rest[:, 0]) < 0.12), "thigh": thigh}


@pytest.mark.parametrize("name", list(POSES))
def test_scan_is_watertight_and_the_garment_is_tight(body, name) -> None:
    """The dressed scan is closed; the cloth covers the torso and upper thighs and hugs them.

    Measured in these poses: every sampled skin point there lies under cloth; the cloth lies a
    median 9.3–9.7 mm off the torso (ease 7.5 mm) and 5.5 mm off the thighs (ease 5 mm).
    """
    parts = body_parts(body.faces)
    pose = POSES[name]
    vertices, joints = body.pose(pose)
    garment = tight_garment(vertices[0], body.weights, joints[0], pose)
    assert len(garment) == 6 and all(g.is_watertight and g.volume > 0 for g in garment)
    scan = union_scan(vertices[0], body.faces, parts, garment)
    naked = union_scan(vertices[0], body.faces, parts, [])
    assert scan.is_watertight and scan.is_winding_consistent, name
    assert scan.volume > naked.volume + 0.003, name  # the cloth adds a few litres

    skin = trimesh.sample.sample_surface(naked, 20000, seed=0)[0]
    cloth = trimesh.sample.sample_surface(scan, 20000, seed=0)[0]
    skin_at, cloth_at = _regions(body, skin, vertices[0]), _regions(body, cloth, vertices[0])
    for region in ("torso", "thigh"):
        covered = np.mean(_distance(skin[skin_at[region]], scan) > 0.002)  # skin under cloth
        gap = _distance(cloth[cloth_at[region]], naked)  # cloth to skin
        assert covered > 0.95, (name, region, covered)
        assert np.median(gap) < 0.012 and np.percentile(gap, 90) < 0.02, (name, region, np.median(gap))


def test_garment_is_not_the_skinned_rest_garment(body) -> None:
    """The true bent-pose garment lies millimetres off the rest-pose garment skinned with body weights.

    The rest garment's vertices take their nearest rest-body vertex's weights; the distance is
    measured from area samples of the true garment to the skinned one. Measured: walk 2.0 mm,
    squat 2.8 mm mean (the folds and the riding-up hems, near the joints; elsewhere the tight cloth
    does follow its bones).
    """
    rest = tight_garment(body.vertices, body.weights, body.rest_joints(), np.zeros(72))
    rest_vertices = np.vstack([g.vertices for g in rest])
    rest_faces = trimesh.util.concatenate(rest).faces
    _, nearest = trimesh.proximity.ProximityQuery(
        trimesh.Trimesh(body.vertices, body.faces, process=False)
    ).vertex(rest_vertices)
    fk = Skeleton(body.skeleton, torch.float64)
    gaps = {}
    for name, pose in (("walk", POSES["walk"]), ("squat", SQUAT)):
        vertices, joints = body.pose(pose)
        true = trimesh.util.concatenate(tight_garment(vertices[0], body.weights, joints[0], pose))
        _, transforms = fk(
            torch.as_tensor(pose[None]),
            torch.as_tensor(body.betas[None]),
            torch.zeros(1, 3, dtype=torch.float64),
        )
        skinned = skin_points(
            torch.as_tensor(rest_vertices[None]), torch.as_tensor(body.weights[nearest][None]), transforms
        )[0].numpy()
        samples = trimesh.sample.sample_surface(true, 20000, seed=0)[0]
        gaps[name] = _distance(samples, trimesh.Trimesh(skinned, rest_faces, process=False))
    assert gaps["squat"].mean() > 0.002, f"mean LBS gap {gaps['squat'].mean() * 1000:.1f} mm"
    assert gaps["walk"].mean() > 0.0012, f"mean LBS gap {gaps['walk'].mean() * 1000:.1f} mm"
    assert np.percentile(gaps["squat"], 90) > 0.005  # centimetre-scale near the bent joints
    assert max(g.mean() for g in gaps.values()) < 0.03  # still the same tight garment


def test_garment_is_deterministic_in_seed(body) -> None:
    vertices, joints = body.pose(SQUAT)
    args = (vertices[0], body.weights, joints[0], SQUAT, TightStyle())
    a, b, c = tight_garment(*args, seed=3), tight_garment(*args, seed=3), tight_garment(*args, seed=4)
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.vertices, y.vertices) and np.array_equal(x.faces, y.faces)
    assert any(not np.array_equal(x.vertices, z.vertices) for x, z in zip(a, c, strict=True))
