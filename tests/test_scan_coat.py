"""The scan's coat: parts that nearly touch fuse, no slit or void is left inside, the rest is kept."""

import numpy as np
import trimesh

from ngif_train.body.mannequin import load_mannequin
from ngif_train.body.parts import body_parts
from ngif_train.synth.scan import COAT, union_scan


def _boxes(*boxes: tuple[tuple[float, float, float], tuple[float, float, float]]):
    """Closed boxes (centre, extents) as one vertex and face array with their face index sets, the
    layout of the body's parts; subdivided, so their flat sides move by the whole coat."""
    verts, faces, parts = [], [], []
    for centre, extents in boxes:
        box = trimesh.creation.box(extents=extents).subdivide().subdivide().subdivide()
        start = sum(len(f) for f in faces)
        parts.append(np.arange(start, start + len(box.faces)))
        faces.append(box.faces + sum(len(v) for v in verts))
        verts.append(box.vertices + np.asarray(centre))
    return np.concatenate(verts), np.concatenate(faces), parts


def test_parts_closer_than_twice_the_coat_fuse_and_farther_ones_stay_apart() -> None:
    cube = (0.1, 0.1, 0.1)
    for gap, pieces in ((2 * COAT - 0.0005, 1), (2 * COAT + 0.0005, 2)):
        verts, faces, parts = _boxes(((0, 0, 0), cube), ((0.1 + gap, 0, 0), cube))
        assert len(union_scan(verts, faces, parts, [], coat=0.0).split(only_watertight=False)) == 2
        scan = union_scan(verts, faces, parts, [], coat=COAT)
        assert scan.is_watertight
        assert len(scan.split(only_watertight=False)) == pieces


def test_a_void_the_fused_parts_enclose_is_filled() -> None:
    """Six slabs round a hollow, apart by slits that the coat closes: a closed box, solid inside."""
    t, slit = 0.01, COAT  # slab thickness; slits narrower than 2 × the coat
    walls = []
    for axis in range(3):
        for side in (-1, 1):
            centre, extents = np.zeros(3), np.full(3, 0.1 - 2 * slit)
            centre[axis], extents[axis] = side * (0.05 + t / 2), t
            walls.append((tuple(centre), tuple(extents)))
    verts, faces, parts = _boxes(*walls)
    centre = np.zeros((1, 3))
    bare = union_scan(verts, faces, parts, [], coat=0.0)
    assert len(bare.split(only_watertight=False)) == 6 and not bare.contains(centre)[0]
    scan = union_scan(verts, faces, parts, [], coat=COAT)
    assert len(scan.split(only_watertight=False)) == 1 and scan.is_watertight
    assert scan.contains(centre)[0]
    assert scan.volume > bare.volume + 0.1**3  # the slabs, the whole hollow, and the coat


def test_the_mannequin_scan_has_no_slit_and_moves_its_surface_by_the_coat() -> None:
    body = load_mannequin()
    parts = body_parts(body.faces)
    bare = union_scan(body.vertices, body.faces, parts, [], coat=0.0)
    coated = union_scan(body.vertices, body.faces, parts, [], coat=COAT)
    assert len(coated.split(only_watertight=False)) == 1 < len(bare.split(only_watertight=False))
    # the outer surface moves out by the coat: sampled bare points lie COAT inside the coated scan
    points, _ = trimesh.sample.sample_surface(bare, 4000, seed=0)
    depth = trimesh.proximity.signed_distance(coated, points)  # + inside
    assert np.median(depth) > 0.8 * COAT and np.percentile(depth, 95) < 3 * COAT

    # slit walls (surface facing other surface within 2 mm across outside space) mostly gone
    def walls(mesh: trimesh.Trimesh) -> float:
        pts, face = trimesh.sample.sample_surface(mesh, 6000, seed=1)
        normal = mesh.face_normals[face]
        hits = mesh.ray.intersects_location(pts + 1e-5 * normal, normal, multiple_hits=False)
        return np.mean(np.linalg.norm(hits[0] - pts[hits[1]], axis=1) < 0.002) * len(hits[1]) / len(pts)

    assert walls(coated) < 0.5 * walls(bare)
