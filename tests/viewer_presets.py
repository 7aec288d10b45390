"""The viewer's presets (ngif_serve/static/viewer.js) as SMPL poses, read from its own tables."""

import re
from pathlib import Path

import numpy as np

VIEWER_JS = Path(__file__).parents[1] / "ngif_serve" / "static" / "viewer.js"


def viewer_presets() -> dict[str, np.ndarray]:
    """Preset name → pose (72,), from viewer.js's SLIDERS (label, joint, axis, sign) and PRESETS."""
    js = VIEWER_JS.read_text()
    sliders = {
        label: (int(joint), int(axis), int(sign))
        for label, joint, axis, sign in re.findall(r'\["([^"]+)", (\d+), (\d), (-?1),', js)
    }
    start = js.index("const PRESETS = {")
    table = js[start : js.index("};", start)]
    presets = {}
    for name, body in re.findall(r'"?([\w-]+)"?: \{([^}]*)\}', table):
        pose = np.zeros(72)
        for label, degrees in re.findall(r'"([^"]+)": (-?\d+)', body):
            joint, axis, sign = sliders[label]
            pose[3 * joint + axis] += sign * np.radians(float(degrees))
        presets[name] = pose
    return presets
