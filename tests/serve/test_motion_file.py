"""Motion files: the AMASS layouts map to SMPL's 24 joints; bad files give one clear error line."""

from __future__ import annotations

import numpy as np
import pytest
from motions import json_motion, npz_motion

from ngif_serve.engine.motion import MotionError, frame_range
from ngif_serve.engine.motion_file import read_motion

FRAMES = 3


def numbered(width: int) -> np.ndarray:
    """[FRAMES, width] poses whose every value says its frame, joint and axis."""
    frame, column = np.meshgrid(np.arange(FRAMES), np.arange(width), indexing="ij")
    return 0.1 * frame + 0.001 * column


def joint(poses: np.ndarray, j: int) -> np.ndarray:
    return poses[:, 3 * j : 3 * j + 3]


@pytest.mark.parametrize(
    ("width", "left_hand", "right_hand", "rate_key"),
    [
        (72, 22, 23, "mocap_framerate"),  # SMPL: as it is
        (156, 22, 37, "mocap_framerate"),  # SMPL-H: 22 body, 15 left-hand, 15 right-hand joints
        (165, 25, 40, "mocap_frame_rate"),  # SMPL-X: 22 body, jaw, 2 eyes, then the hands
    ],
)
def test_amass_layouts_map_to_smpl_joints(width: int, left_hand: int, right_hand: int, rate_key: str) -> None:
    source = numbered(width)
    trans = np.arange(FRAMES * 3).reshape(FRAMES, 3) * 0.1
    betas = np.linspace(-1, 1, 16)  # AMASS has 16; the model takes 10
    data = npz_motion(poses=source, trans=trans, betas=betas, **{rate_key: np.array(120.0)})
    motion = read_motion(data)
    assert motion.poses.shape == (FRAMES, 72) and motion.fps == 120.0
    np.testing.assert_allclose(motion.poses[:, :66], source[:, :66], atol=1e-7)  # pelvis … wrists
    np.testing.assert_allclose(joint(motion.poses, 22), joint(source, left_hand), atol=1e-7)
    np.testing.assert_allclose(joint(motion.poses, 23), joint(source, right_hand), atol=1e-7)
    np.testing.assert_allclose(motion.trans, trans, atol=1e-7)
    np.testing.assert_allclose(motion.betas, betas[:10], atol=1e-7)


def test_json_motion_and_frame_selection() -> None:
    motion = read_motion(json_motion(numbered(72), 30, trans=[[0, 0, 0]] * FRAMES, betas=[0.5]))
    assert motion.betas is not None and motion.betas.tolist() == [0.5] + [0.0] * 9
    picked = motion.selected(*frame_range("1:"), every=2)
    assert len(picked) == 1 and picked.fps == 15.0
    np.testing.assert_allclose(picked.poses[0], numbered(72)[1], atol=1e-7)
    assert read_motion(json_motion(numbered(72), 30)).betas is None  # the model's subject's


def test_up_axis_defaults_by_format_and_is_overridden() -> None:
    npz, json_y = npz_motion(poses=GOOD, mocap_framerate=30.0), json_motion(GOOD, 30)
    json_z = json_motion(GOOD, 30, up="z")
    assert [read_motion(data).up for data in (npz, json_y, json_z)] == ["z", "y", "z"]
    assert [read_motion(data, "y").up for data in (npz, json_y, json_z)] == ["y", "y", "y"]
    assert read_motion(json_y, "z").up == "z"
    assert read_motion(npz).selected(1, None, 2).up == "z"


GOOD = numbered(72)
NAN = GOOD.copy()
NAN[1, 5] = np.nan
BAD = {
    "unknown layout": (npz_motion(poses=numbered(99), mocap_framerate=30.0), "unknown pose layout"),
    "one-dimensional poses": (npz_motion(poses=np.zeros(72), mocap_framerate=30.0), "shape (72,)"),
    "NaN pose": (npz_motion(poses=NAN, mocap_framerate=30.0), "NaN"),
    "pose out of range": (npz_motion(poses=GOOD + 7, mocap_framerate=30.0), "beyond"),
    "trans of another length": (
        npz_motion(poses=GOOD, trans=np.zeros((2, 3)), mocap_framerate=30.0),
        "trans has shape (2, 3)",
    ),
    "no frame rate": (npz_motion(poses=GOOD), "no frame rate"),
    "zero frame rate": (npz_motion(poses=GOOD, mocap_framerate=0.0), "frame rate 0"),
    "no poses": (npz_motion(trans=np.zeros((3, 3)), mocap_framerate=30.0), "no 'poses'"),
    "no frames": (npz_motion(poses=np.zeros((0, 72)), mocap_framerate=30.0), "empty"),
    "string poses": (npz_motion(poses=np.array([["a"] * 72]), mocap_framerate=30.0), "not numeric"),
    "truncated npz": (npz_motion(poses=GOOD, mocap_framerate=30.0)[:200], "not a readable .npz"),
    "not JSON": (b"\x00\x01garbage", "not valid JSON"),
    "JSON without fps": (b'{"poses": [[0]]}', "no 'fps'"),
    "JSON ragged poses": (b'{"fps": 30, "poses": [[0, 0], [0]]}', "not regular arrays"),
    "JSON NaN": (b'{"fps": 30, "poses": [[NaN' + b", 0" * 71 + b"]]}", "NaN"),
    "JSON unknown key": (b'{"fps": 30, "poses": [], "speed": 2}', "unknown keys"),
    "JSON list": (b"[[0, 0, 0]]", "is an object"),
    "too many betas": (json_motion(GOOD, 30, betas=[0] * 11), "at most 10"),
    "JSON unknown up": (json_motion(GOOD, 30, up="x"), "up must be 'y' or 'z', got 'x'"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_motions_give_one_clear_line(name: str) -> None:
    data, expected = BAD[name]
    with pytest.raises(MotionError) as caught:
        read_motion(data)
    message = str(caught.value)
    assert expected in message and "\n" not in message, message


@pytest.mark.parametrize("text", ["3", "a:b", "-1:2", "1:2:3"])
def test_bad_frame_ranges(text: str) -> None:
    with pytest.raises(MotionError, match="A:B"):
        frame_range(text)
