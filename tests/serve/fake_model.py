"""A fake ngif model built with ``onnx.helper`` (no torch) from the export contract
(``ngif_serve.engine.contract``: names, shapes, metadata) and the real SMPL tree (``smpl_tree``).

The body is a smooth union of capsules between the posed joints of an SMPL-like skeleton
(with end sites for the head, fingers and toes; the finger plates are thin, 1.2 cm). Joints
follow SMPL forward kinematics: per-joint axis-angle, root orientation about the root joint,
then ``transl``. ``betas[0]`` scales height, ``betas[1]`` girth. Normals are the analytic
gradient of the smooth minimum. A pose with any component beyond ``POSE_TRAINED`` has no
surface. Optional dense MLP branches (tiny output weight) give the SDF and normal paths the cost
of a real network, so the SDF-only graph cut is measurable. Its metadata has the graph digest and
reference outputs the exporter records, so the server verifies it at load.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper

from ngif_serve.engine.contract import INPUTS, OUTPUTS, contract_metadata
from ngif_serve.engine.integrity import integrity_metadata
from ngif_train.body.smpl_tree import JOINT_NAMES, NUM_JOINTS, PARENTS

REST = [
    (0, 0.93, 0), (0.09, 0.84, 0), (-0.09, 0.84, 0), (0, 1.04, -0.01), (0.10, 0.48, 0),
    (-0.10, 0.48, 0), (0, 1.17, 0), (0.10, 0.08, -0.03), (-0.10, 0.08, -0.03), (0, 1.23, 0.01),
    (0.11, 0.02, 0.10), (-0.11, 0.02, 0.10), (0, 1.44, -0.01), (0.07, 1.35, 0), (-0.07, 1.35, 0),
    (0, 1.53, 0.03), (0.19, 1.38, -0.01), (-0.19, 1.38, -0.01), (0.45, 1.38, -0.02),
    (-0.45, 1.38, -0.02), (0.71, 1.38, -0.01), (-0.71, 1.38, -0.01), (0.79, 1.38, -0.01),
    (-0.79, 1.38, -0.01),
]  # fmt: skip
# End sites (parent joint, rest position): head top, finger tips, toe tips.
END_SITES = [
    (15, (0, 1.68, 0.02)),
    (22, (0.90, 1.38, -0.01)),
    (23, (-0.90, 1.38, -0.01)),
    (10, (0.11, 0.02, 0.18)),
    (11, (-0.11, 0.02, 0.18)),
]
# Capsules (point a, point b, radius m); points index joints, then end sites (24 + i).
CAPSULES = [
    (0, 1, 0.085), (0, 2, 0.085), (0, 3, 0.12), (1, 4, 0.075), (2, 5, 0.075), (4, 7, 0.05),
    (5, 8, 0.05), (7, 10, 0.04), (8, 11, 0.04), (10, 27, 0.03), (11, 28, 0.03), (3, 6, 0.12),
    (6, 9, 0.12), (9, 12, 0.07), (12, 15, 0.05), (15, 24, 0.09), (9, 13, 0.06), (9, 14, 0.06),
    (13, 16, 0.05), (14, 17, 0.05), (16, 18, 0.045), (17, 19, 0.045), (18, 20, 0.035),
    (19, 21, 0.035), (20, 22, 0.025), (21, 23, 0.025), (22, 25, 0.012), (23, 26, 0.012),
]  # fmt: skip
SMOOTHING_M = 0.01
BOUNDS_MARGIN_M = 0.26
POSE_TRAINED = 3.0  # radians; beyond this the fake's surface disappears (an "empty surface" pose)


def pose_from(joint_values: dict[int, tuple[float, float, float]]) -> list[float]:
    """A 72-vector with the given per-joint axis-angle triples."""
    pose = np.zeros(72)
    for joint, triple in joint_values.items():
        pose[3 * joint : 3 * joint + 3] = triple
    return pose.tolist()


POSES = {
    "t_pose": pose_from({}),
    "a_pose": pose_from({16: (0, 0, -0.8), 17: (0, 0, 0.8)}),
    "walk": pose_from(
        {
            1: (-0.5, 0, 0),
            2: (0.3, 0, 0),
            4: (0.4, 0, 0),
            16: (0, 0, -1.2),
            17: (0, 0, 1.2),
            18: (0, -0.4, 0),
            19: (0, 0.6, 0),
        }
    ),
    "turned_sitting": pose_from(
        {
            0: (0, 1.2, 0),
            1: (-1.5, 0, 0),
            2: (-1.5, 0, 0),
            4: (1.5, 0, 0),
            5: (1.5, 0, 0),
            12: (0.3, 0.4, 0),
            17: (0, 0, -1.9),
            19: (0, 1.2, 0),
        }
    ),
}


class _Graph:
    """Tiny helper that names ONNX nodes and initialisers."""

    def __init__(self) -> None:
        self.nodes: list[onnx.NodeProto] = []
        self.inits: list[onnx.TensorProto] = []
        self._n = 0

    def _name(self, stem: str) -> str:
        self._n += 1
        return f"{stem}_{self._n}"

    def const(self, value: np.ndarray | float | list, dtype: type = np.float32) -> str:
        name = self._name("c")
        self.inits.append(numpy_helper.from_array(np.asarray(value, dtype=dtype), name))
        return name

    def op(self, op_type: str, *inputs: str, out: str | None = None, **attrs: object) -> str:
        name = out or self._name(op_type.lower())
        self.nodes.append(helper.make_node(op_type, list(inputs), [name], **attrs))
        return name

    def reduce(self, op_type: str, x: str, axis: int, keep: int = 0) -> str:
        return self.op(op_type, x, self.const([axis], np.int64), keepdims=keep)

    def reshape(self, x: str, shape: list[int]) -> str:
        return self.op("Reshape", x, self.const(shape, np.int64))

    def row(self, x: str, i: int) -> str:
        """``x[i]`` along axis 0 (rank drops by one)."""
        return self.op("Gather", x, self.const(i, np.int64), axis=0)

    def norm(self, x: str, axis: int, eps: float = 1e-12) -> str:
        sq = self.reduce("ReduceSum", self.op("Mul", x, x), axis, keep=1)
        return self.op("Sqrt", self.op("Add", sq, self.const(eps)))


def _rodrigues(g: _Graph, pose: str) -> str:
    """[72] axis-angle → [24,3,3] rotation matrices."""
    r = g.reshape(pose, [NUM_JOINTS, 3])
    angle = g.norm(r, axis=1)  # [24,1]
    axis = g.op("Div", r, angle)
    x, y, z = (g.op("Gather", axis, g.const([i], np.int64), axis=1) for i in range(3))
    zero = g.op("Mul", x, g.const(0.0))
    nx, ny, nz = (g.op("Neg", v) for v in (x, y, z))
    k = g.reshape(g.op("Concat", zero, nz, y, z, zero, nx, ny, x, zero, axis=1), [NUM_JOINTS, 3, 3])
    sin = g.reshape(g.op("Sin", angle), [NUM_JOINTS, 1, 1])
    one_minus_cos = g.reshape(g.op("Sub", g.const(1.0), g.op("Cos", angle)), [NUM_JOINTS, 1, 1])
    kk = g.op("MatMul", k, k)
    rot = g.op("Add", g.op("Mul", sin, k), g.op("Mul", one_minus_cos, kk))
    return g.op("Add", rot, g.const(np.eye(3)))


def _posed_points(g: _Graph, pose: str, betas: str, transl: str) -> str:
    """Forward kinematics of joints and end sites → [24 + E, 3]."""
    rots = _rodrigues(g, pose)
    height = g.op("Add", g.const(1.0), g.op("Mul", g.row(betas, 0), g.const(0.05)))
    rest = g.op("Mul", g.const(REST), height)  # [24,3]
    root = g.op("Add", g.row(rest, 0), transl)
    glob_r: list[str] = [g.row(rots, 0)]
    posed: list[str] = [root]
    for j in range(1, NUM_JOINTS):
        p = PARENTS[j]
        offset = g.reshape(g.op("Sub", g.row(rest, j), g.row(rest, p)), [3, 1])
        posed.append(g.op("Add", g.reshape(g.op("MatMul", glob_r[p], offset), [3]), posed[p]))
        glob_r.append(g.op("MatMul", glob_r[p], g.row(rots, j)))
    for p, site in END_SITES:
        local = g.op("Mul", g.const(np.subtract(site, REST[p])), height)
        offset = g.reshape(local, [3, 1])
        posed.append(g.op("Add", g.reshape(g.op("MatMul", glob_r[p], offset), [3]), posed[p]))
    return g.op("Concat", *(g.reshape(v, [1, 3]) for v in posed), axis=0)


def _mlp(g: _Graph, points: str, width: int, layers: int, out_dim: int, seed: int) -> str:
    """A dense tanh MLP on the points (cost only: its output is scaled by 1e-7)."""
    rng = np.random.default_rng(seed)
    h, d_in = points, 3
    for _ in range(layers):
        w = rng.normal(0, 1 / np.sqrt(d_in), (d_in, width))
        h = g.op("Tanh", g.op("Add", g.op("MatMul", h, g.const(w)), g.const(np.zeros(width))))
        d_in = width
    out = g.op("MatMul", h, g.const(rng.normal(0, 1e-7 / np.sqrt(d_in), (d_in, out_dim))))
    return out


def build_fake_model(
    mlp_width: int = 0,
    mlp_layers: int = 0,
    normal_mlp_layers: int | None = None,
    default_betas: tuple[float, ...] = (0.0,) * 10,
) -> onnx.ModelProto:
    """Build the fake model; ``mlp_width > 0`` adds network-like cost to both branches;
    ``default_betas`` is the subject's shape its metadata records (and its training range)."""
    g = _Graph()
    cap_a = g.const([a for a, _, _ in CAPSULES], np.int64)
    cap_b = g.const([b for _, b, _ in CAPSULES], np.int64)
    posed = _posed_points(g, "pose", "betas", "transl")
    joints = g.op("Slice", posed, *(g.const([v], np.int64) for v in (0, NUM_JOINTS, 0)))
    g.op("Identity", joints, out="joints")
    a = g.op("Gather", posed, cap_a, axis=0)  # [S,3]
    ab = g.op("Sub", g.op("Gather", posed, cap_b, axis=0), a)
    girth = g.op("Add", g.const(1.0), g.op("Mul", g.row("betas", 1), g.const(0.05)))
    radius = g.op("Mul", g.const([r for _, _, r in CAPSULES]), girth)
    pa = g.op("Sub", g.op("Unsqueeze", "points", g.const([1], np.int64)), a)  # [N,S,3]
    t = g.op(
        "Div", g.reduce("ReduceSum", g.op("Mul", pa, ab), 2), g.reduce("ReduceSum", g.op("Mul", ab, ab), 1)
    )
    t = g.op("Clip", t, g.const(0.0), g.const(1.0))
    q = g.op("Sub", pa, g.op("Mul", g.op("Unsqueeze", t, g.const([2], np.int64)), ab))
    qn = g.norm(q, axis=2)  # [N,S,1]
    dist = g.op("Sub", g.reshape(qn, [0, -1]), radius)  # [N,S]
    dmin = g.reduce("ReduceMin", dist, 1, keep=1)
    scaled = g.op("Div", g.op("Sub", dist, dmin), g.const(-SMOOTHING_M))
    lse = g.op("Log", g.reduce("ReduceSum", g.op("Exp", scaled), 1, keep=1))
    sdf = g.op("Sub", dmin, g.op("Mul", lse, g.const(SMOOTHING_M)))  # [N,1]
    weights = g.op("Unsqueeze", g.op("Softmax", scaled, axis=1), g.const([2], np.int64))
    grad = g.reduce("ReduceSum", g.op("Mul", weights, g.op("Div", q, qn)), 1)  # [N,3]
    # Far outside "training" (any |pose component| > POSE_TRAINED) the surface vanishes: +10 m/rad.
    excess = g.op(
        "Relu", g.op("Sub", g.reduce("ReduceMax", g.op("Abs", "pose"), 0, keep=1), g.const(POSE_TRAINED))
    )
    sdf = g.op("Add", sdf, g.op("Mul", excess, g.const(10.0)))
    if mlp_width > 0:
        sdf = g.op("Add", sdf, _mlp(g, "points", mlp_width, mlp_layers, 1, seed=1))
        n_layers = mlp_layers if normal_mlp_layers is None else normal_mlp_layers
        grad = g.op("Add", grad, _mlp(g, "points", mlp_width, n_layers, 3, seed=2))
    g.op("Reshape", sdf, g.const([-1], np.int64), out="sdf")
    g.op("Div", grad, g.norm(grad, axis=1), out="normals")
    f32 = TensorProto.FLOAT
    graph = helper.make_graph(
        g.nodes,
        "ngif_fake",
        [helper.make_tensor_value_info(name, f32, shape) for name, shape in INPUTS.items()],
        [helper.make_tensor_value_info(name, f32, shape) for name, shape in OUTPUTS.items()],
        initializer=g.inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)], producer_name="ngif-fake")
    model.ir_version = 9
    meta = contract_metadata(
        version="0.0.0+fake",
        config={"fake": True, "mlp_width": mlp_width, "mlp_layers": mlp_layers},
        checkpoint_sha256="0" * 64,
        joint_names=JOINT_NAMES,
        bounds_margin=BOUNDS_MARGIN_M,
        default_betas=default_betas,
        betas_range=[(b, b) for b in default_betas],  # a single-subject model's, as exported
        outputs=list(OUTPUTS),
        # as real exports record it: the training data by absolute path (the server names it only)
        provenance={"data": "/home/trainer/runs/fake-data", "subject": "fake"},
    )
    session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])

    def run(feeds: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return dict(zip(OUTPUTS, session.run(list(OUTPUTS), feeds), strict=True))

    helper.set_model_props(model, meta | integrity_metadata(model, run, default_betas))
    onnx.checker.check_model(model, full_check=True)
    return model


def write_fake_model(path: Path, **kwargs: Any) -> Path:
    """Build the fake model and save it to ``path``."""
    onnx.save(build_fake_model(**kwargs), str(path))
    return path
