"""An independent reader of animated GLBs for the tests: accessors (strided, normalized, quantized),
each frame's mesh in world coordinates, and which frames a STEP animation shows at a time."""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass

import numpy as np

_DTYPES = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_WIDTH = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}


@dataclass(frozen=True)
class FrameMesh:
    vertices: np.ndarray  # float64 [V,3], world
    normals: np.ndarray  # float64 [V,3]
    faces: np.ndarray  # int64 [F,3]


class AnimatedGlb:
    def __init__(self, data: bytes) -> None:
        magic, version, total = struct.unpack_from("<4sII", data)
        assert (magic, version, total) == (b"glTF", 2, len(data))
        json_len, _ = struct.unpack_from("<I4s", data, 12)
        self.doc = json.loads(data[20 : 20 + json_len])
        bin_len, kind = struct.unpack_from("<I4s", data, 20 + json_len)
        assert kind == b"BIN\0"
        self.bin = data[28 + json_len : 28 + json_len + bin_len]

    def accessor(self, index: int) -> np.ndarray:
        acc = self.doc["accessors"][index]
        view = self.doc["bufferViews"][acc["bufferView"]]
        dtype = np.dtype(_DTYPES[acc["componentType"]])
        width = _WIDTH[acc["type"]]
        stride = view.get("byteStride", dtype.itemsize * width)
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        rows = np.frombuffer(self.bin, np.uint8, stride * acc["count"], start).reshape(acc["count"], stride)
        values = rows[:, : dtype.itemsize * width].copy().view(dtype).reshape(acc["count"], width)
        if acc.get("normalized"):
            values = np.maximum(values / np.iinfo(dtype).max, -1.0)
        return values.astype(np.float64) if width > 1 else values[:, 0]

    @property
    def frame_nodes(self) -> list[int]:
        return self.doc["scenes"][self.doc["scene"]]["nodes"]

    def frame(self, i: int) -> FrameMesh:
        """Frame ``i``'s mesh, its mesh node's translation and scale applied (the frame node's
        scale is the animated switch, left out)."""
        (child,) = self.doc["nodes"][self.frame_nodes[i]]["children"]
        node = self.doc["nodes"][child]
        (primitive,) = self.doc["meshes"][node["mesh"]]["primitives"]
        position = self.accessor(primitive["attributes"]["POSITION"])
        vertices = (
            np.asarray(node.get("translation", [0, 0, 0]))
            + np.asarray(node.get("scale", [1, 1, 1])) * position
        )
        faces = self.accessor(primitive["indices"]).astype(np.int64).reshape(-1, 3)
        return FrameMesh(vertices, self.accessor(primitive["attributes"]["NORMAL"]), faces)

    def visible_at(self, t: float) -> list[int]:
        """The frames whose node scale, from the STEP keyframes, is non-zero at time ``t``."""
        (animation,) = self.doc["animations"]
        shown = []
        for channel in animation["channels"]:
            sampler = animation["samplers"][channel["sampler"]]
            assert sampler["interpolation"] == "STEP" and channel["target"]["path"] == "scale"
            times, scales = self.accessor(sampler["input"]), self.accessor(sampler["output"])
            key = max(int(np.searchsorted(times, t, side="right")) - 1, 0)
            if scales[key].max() > 0:
                shown.append(self.frame_nodes.index(channel["target"]["node"]))
        return sorted(shown)
