"""Binary glTF 2.0 of a motion: one mesh per frame, each shown for its time step.

Frame ``i`` is a node whose scale is 1 from ``i / fps`` to ``(i + 1) / fps`` and 0 otherwise (STEP
keyframes; the last frame stays on to the end, ``N / fps``); without animation only frame 0 shows.
Meshes use ``KHR_mesh_quantization``: each frame's positions are uint16 on its own box, undone by
a child node's translation and uniform scale (uniform, so the normals need no correction); normals
are normalized int8; indices uint16 when the mesh has under 65 535 vertices.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ngif_serve.engine.glb import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, FLOAT, MATERIAL, UINT32, pack_glb
from ngif_serve.engine.pipeline import Surface

BYTE, USHORT = 5120, 5123
_QUANTIZATION = "KHR_mesh_quantization"
_POSITION_STEPS = 65535  # uint16 grid steps across a frame's longest side


class _Buffer:
    """The binary chunk being built: 4-byte aligned views and their accessors."""

    def __init__(self) -> None:
        self.blobs: list[bytes] = []
        self.size = 0
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def add(self, data: np.ndarray, accessor: dict[str, Any], target: int | None, stride: int | None) -> int:
        """Append ``data`` as one view with one accessor; returns the accessor's index."""
        blob = np.ascontiguousarray(data).tobytes()
        view: dict[str, Any] = {"buffer": 0, "byteOffset": self.size, "byteLength": len(blob)}
        if target is not None:
            view["target"] = target
        if stride is not None:
            view["byteStride"] = stride
        padded = blob + b"\0" * (-len(blob) % 4)
        self.blobs.append(padded)
        self.size += len(padded)
        self.views.append(view)
        self.accessors.append({"bufferView": len(self.views) - 1, **accessor})
        return len(self.accessors) - 1


def quantized_positions(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """uint16 [V,3] grid coordinates, the box origin [3] and the grid step: ``origin + step * q``."""
    origin = vertices.min(axis=0).astype(np.float64)
    extent = float((vertices.max(axis=0) - origin).max())
    step = extent / _POSITION_STEPS if extent > 0 else 1.0
    grid = np.rint((vertices - origin) / step).clip(0, _POSITION_STEPS).astype("<u2")
    return grid, origin, step


def quantized_normals(normals: np.ndarray) -> np.ndarray:
    """Normalized int8 [V,3] of unit ``normals``."""
    return np.rint(np.clip(normals, -1, 1) * 127).astype("<i1")


def _padded4(values: np.ndarray) -> np.ndarray:
    """[V,3] → [V,4] with a zero column: each vertex attribute element starts 4-byte aligned."""
    return np.concatenate([values, np.zeros((len(values), 1), values.dtype)], axis=1)


def _mesh(buffer: _Buffer, surface: Surface) -> tuple[dict[str, Any], list[float], float]:
    """One frame's mesh (primitive accessors appended to ``buffer``), its origin and its step."""
    grid, origin, step = quantized_positions(surface.mesh.vertices)
    position = buffer.add(
        _padded4(grid),
        {
            "componentType": USHORT,
            "count": len(grid),
            "type": "VEC3",
            "min": grid.min(axis=0).tolist(),
            "max": grid.max(axis=0).tolist(),
        },
        ARRAY_BUFFER,
        8,
    )
    normal = buffer.add(
        _padded4(quantized_normals(surface.normals)),
        {"componentType": BYTE, "normalized": True, "count": len(grid), "type": "VEC3"},
        ARRAY_BUFFER,
        4,
    )
    small = len(grid) < np.iinfo(np.uint16).max  # 65535 is the primitive restart value
    faces = surface.mesh.faces.astype("<u2" if small else "<u4")
    indices = buffer.add(
        faces.reshape(-1),
        {"componentType": USHORT if small else UINT32, "count": faces.size, "type": "SCALAR"},
        ELEMENT_ARRAY_BUFFER,
        None,
    )
    primitive = {"attributes": {"POSITION": position, "NORMAL": normal}, "indices": indices, "material": 0}
    return {"primitives": [primitive]}, origin.tolist(), step


def _visibility(buffer: _Buffer, frame: int, count: int, fps: float) -> tuple[int, int]:
    """Time and scale accessors of frame ``frame``'s STEP keyframes: on during its step."""
    last = frame == count - 1  # stays on to the end
    keys = {0: 0.0, frame: 1.0, frame + 1: float(last), count: float(last)}  # frame 0 overrides key 0
    at, values = zip(*sorted(keys.items()), strict=True)
    times = (np.array(at, np.float64) / fps).astype("<f4")
    scales = np.repeat(np.array(values, "<f4")[:, None], 3, axis=1)
    time_accessor = buffer.add(
        times,
        {
            "componentType": FLOAT,
            "count": len(times),
            "type": "SCALAR",
            "min": [float(times.min())],
            "max": [float(times.max())],
        },
        None,
        None,
    )
    scale_accessor = buffer.add(
        scales, {"componentType": FLOAT, "count": len(scales), "type": "VEC3"}, None, None
    )
    return time_accessor, scale_accessor


def encode_animated_glb(frames: Sequence[Surface], fps: float, extras: dict[str, Any]) -> bytes:
    """GLB bytes showing ``frames`` one after another at ``fps``; ``extras`` go into ``asset``."""
    buffer = _Buffer()
    count = len(frames)
    frame_nodes: list[dict[str, Any]] = []  # node i: frame i's switch; node count + i: its mesh
    mesh_nodes: list[dict[str, Any]] = []
    meshes: list[dict[str, Any]] = []
    samplers: list[dict[str, Any]] = []
    for i, surface in enumerate(frames):
        mesh, origin, step = _mesh(buffer, surface)
        meshes.append(mesh)
        mesh_nodes.append({"mesh": i, "translation": origin, "scale": [step] * 3})
        frame_nodes.append(
            {"children": [count + i], "scale": [1.0 if i == 0 else 0.0] * 3, "name": f"frame_{i}"}
        )
        time_accessor, scale_accessor = _visibility(buffer, i, count, fps)
        samplers.append({"input": time_accessor, "output": scale_accessor, "interpolation": "STEP"})
    channels = [{"sampler": i, "target": {"node": i, "path": "scale"}} for i in range(count)]
    doc: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "ngif-serve", "extras": extras},
        "extensionsUsed": [_QUANTIZATION],
        "extensionsRequired": [_QUANTIZATION],
        "scene": 0,
        "scenes": [{"nodes": list(range(count))}],
        "nodes": frame_nodes + mesh_nodes,
        "meshes": meshes,
        "materials": [MATERIAL],
        "animations": [{"name": "motion", "samplers": samplers, "channels": channels}],
        "buffers": [{"byteLength": buffer.size}],
        "bufferViews": buffer.views,
        "accessors": buffer.accessors,
    }
    return pack_glb(doc, b"".join(buffer.blobs))
