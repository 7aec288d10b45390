"""Headless mesh rendering to PNG with matplotlib's Agg backend (no OpenGL, no display).

Orthographic projection, per-face Lambert shading from a light fixed in the camera frame (upper
left, in front), painter's-algorithm depth sort drawn as one PolyCollection per panel. Every panel
of a picture shares one scale (metres per pixel), and each column is centred on the union of its
meshes, so sizes and offsets compare across rows and columns.
"""

import math
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import trimesh
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure

from ngif_serve.engine.atomic import atomic_path

BACKGROUND = "#f4f4f0"
PALETTE = ("#c9a27e", "#7ea3c9", "#8fc17e", "#c97e8f", "#b28fc9")
_LIGHT = np.array([-0.4, 0.5, 1.0]) / math.sqrt(0.16 + 0.25 + 1.0)  # towards the light, camera frame
_AMBIENT = 0.25
_MARGIN = 0.06  # fraction of the panel left empty on each side
_TITLE_PX = 22
_DPI = 100


class View(NamedTuple):
    """A camera direction: `rotation` rows are the screen's right, up and towards-camera axes."""

    name: str
    rotation: np.ndarray  # (3, 3), world -> camera


def yaw_view(degrees: float) -> View:
    """Camera on the horizon at azimuth `degrees` about +y: 0 looks at the front (from +z), 90 from +x."""
    a = math.radians(degrees)
    s, c = math.sin(a), math.cos(a)
    return View(f"{degrees:g}°", np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]]))


VIEWS: dict[str, View] = {
    "front": yaw_view(0.0)._replace(name="front"),
    "side": yaw_view(90.0)._replace(name="side"),
    "back": yaw_view(180.0)._replace(name="back"),
    "top": View("top", np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])),
}


def render_views(
    meshes: Sequence[trimesh.Trimesh],
    path: str | Path,
    *,
    views: Sequence[str | View] = ("front", "side"),
    titles: Sequence[str] | None = None,
    colors: Sequence[str | tuple[float, float, float]] | None = None,
    panel_px: tuple[int, int] = (320, 480),
) -> Path:
    """Write a PNG grid to `path` (atomically): one row per mesh, one column per view.

    `views` are names from VIEWS or View objects; `titles` label the rows; `colors` (any
    matplotlib colour, one per mesh) default to PALETTE. Each panel is `panel_px` (width, height)
    pixels, so the image is exactly (columns·width) × (rows·height). Empty meshes draw blank panels.
    """
    cams = [VIEWS[v] if isinstance(v, str) else v for v in views]
    if not meshes or not cams:
        raise ValueError("need at least one mesh and one view")
    if titles is not None and len(titles) != len(meshes):
        raise ValueError(f"{len(titles)} titles for {len(meshes)} meshes")
    if colors is not None and len(colors) != len(meshes):
        raise ValueError(f"{len(colors)} colours for {len(meshes)} meshes")
    rgb = [to_rgb(c) for c in (colors or [PALETTE[i % len(PALETTE)] for i in range(len(meshes))])]
    rows, cols = len(meshes), len(cams)
    width, height = panel_px
    # (rows, cols) camera-frame vertices, then one scale and a per-column centre for all panels.
    cam_verts = [[np.asarray(m.vertices, dtype=np.float64) @ c.rotation.T for c in cams] for m in meshes]
    centres, metres_per_px = _framing(cam_verts, meshes, width, height - _TITLE_PX)
    half = 0.5 * np.array([width, height - _TITLE_PX]) * metres_per_px

    fig = Figure(figsize=(cols * width / _DPI, rows * height / _DPI), dpi=_DPI, facecolor=BACKGROUND)
    for r, mesh in enumerate(meshes):
        for c, cam in enumerate(cams):
            rect = (c / cols, (rows - 1 - r) / rows, 1 / cols, (height - _TITLE_PX) / height / rows)
            ax = fig.add_axes(rect)
            ax.set_axis_off()
            ax.set_xlim(centres[c][0] - half[0], centres[c][0] + half[0])
            ax.set_ylim(centres[c][1] - half[1], centres[c][1] + half[1])
            ax.add_collection(_shaded_faces(cam_verts[r][c], np.asarray(mesh.faces), rgb[r]))
            label = f"{titles[r]} · {cam.name}" if titles else cam.name
            y_text = 1 - r / rows - 4 / (rows * height)
            fig.text((c + 0.5) / cols, y_text, label, ha="center", va="top", fontsize=9, color="#333333")
    out = Path(path)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=_DPI, facecolor=BACKGROUND)
    return out


def _framing(
    cam_verts: list[list[np.ndarray]], meshes: Sequence[trimesh.Trimesh], width: int, height: int
) -> tuple[list[np.ndarray], float]:
    """Per-column screen centres and the common metres per pixel that fits every panel."""
    centres, scale = [], 0.0
    for c in range(len(cam_verts[0])):
        pts = [cam_verts[r][c][:, :2] for r, m in enumerate(meshes) if len(m.faces)]
        if not pts:
            centres.append(np.zeros(2))
            continue
        stacked = np.concatenate(pts)
        lo, hi = stacked.min(0), stacked.max(0)
        centres.append(0.5 * (lo + hi))
        scale = max(scale, (hi[0] - lo[0]) / width, (hi[1] - lo[1]) / height)
    return centres, (scale or 1.0 / height) / (1 - 2 * _MARGIN)


def _shaded_faces(verts: np.ndarray, faces: np.ndarray, rgb: tuple[float, float, float]) -> PolyCollection:
    """Faces sorted far to near, Lambert-shaded two-sided (so either winding order looks right)."""
    tri = verts[faces]  # (F, 3, 3) in the camera frame, +z towards the viewer
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    lambert = np.abs(normals @ _LIGHT) / np.maximum(lengths[:, 0], 1e-300)
    shade = _AMBIENT + (1 - _AMBIENT) * lambert
    order = np.argsort(tri[:, :, 2].mean(1), kind="stable")
    face_rgb = np.clip(shade[order, None] * np.asarray(rgb)[None], 0.0, 1.0)
    return PolyCollection(
        tri[order, :, :2], facecolors=face_rgb, edgecolors=face_rgb, linewidths=0.25, antialiased=True
    )
