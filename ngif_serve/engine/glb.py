"""Binary glTF 2.0 (GLB) writer for one triangle mesh: POSITION, NORMAL, uint32 indices."""

from __future__ import annotations

import json
import struct
from typing import Any

import numpy as np

MEDIA_TYPE = "model/gltf-binary"
FLOAT, UINT32 = 5126, 5125  # accessor component types
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963  # buffer view targets
MATERIAL = {"pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.78, 0.75, 1.0], "metallicFactor": 0.0}}


def _pad(data: bytes, fill: bytes) -> bytes:
    return data + fill * (-len(data) % 4)


def encode_glb(
    vertices: np.ndarray, normals: np.ndarray, faces: np.ndarray, extras: dict[str, Any] | None = None
) -> bytes:
    """GLB bytes for float32 ``vertices`` [V,3], unit ``normals`` [V,3] and ``faces`` [F,3]."""
    position = np.ascontiguousarray(vertices, dtype="<f4")
    normal = np.ascontiguousarray(normals, dtype="<f4")
    index = np.ascontiguousarray(faces, dtype="<u4")
    blobs = [position.tobytes(), normal.tobytes(), index.tobytes()]
    offsets = np.cumsum([0] + [len(b) for b in blobs[:-1]]).tolist()
    targets = [ARRAY_BUFFER, ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER]
    doc: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "ngif-serve", "extras": extras or {}},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "ngif"}],
        "meshes": [
            {"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "material": 0}]}
        ],
        "materials": [MATERIAL],
        "buffers": [{"byteLength": sum(len(b) for b in blobs)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": off, "byteLength": len(b), "target": t}
            for off, b, t in zip(offsets, blobs, targets, strict=True)
        ],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": FLOAT,
                "count": len(position),
                "type": "VEC3",
                "min": position.min(axis=0).tolist(),
                "max": position.max(axis=0).tolist(),
            },
            {"bufferView": 1, "componentType": FLOAT, "count": len(normal), "type": "VEC3"},
            {"bufferView": 2, "componentType": UINT32, "count": index.size, "type": "SCALAR"},
        ],
    }
    return pack_glb(doc, b"".join(blobs))


def pack_glb(doc: dict[str, Any], binary: bytes) -> bytes:
    """The GLB container: the glTF JSON ``doc`` and its one binary buffer, each chunk padded to 4 bytes."""
    json_chunk = _pad(json.dumps(doc, separators=(",", ":")).encode(), b" ")
    bin_chunk = _pad(binary, b"\0")
    total = 12 + 8 + len(json_chunk) + 8 + len(bin_chunk)
    return b"".join(
        [
            struct.pack("<4sII", b"glTF", 2, total),
            struct.pack("<I4s", len(json_chunk), b"JSON"),
            json_chunk,
            struct.pack("<I4s", len(bin_chunk), b"BIN\0"),
            bin_chunk,
        ]
    )
