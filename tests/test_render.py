"""The headless renderer: PNG size, content, view differences and atomic writes."""

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest
import trimesh
from matplotlib.figure import Figure

from ngif_train.body.mannequin import load_mannequin
from ngif_train.viz.render import BACKGROUND, VIEWS, render_views, yaw_view


@pytest.fixture(scope="module")
def body() -> trimesh.Trimesh:
    b = load_mannequin()
    return trimesh.Trimesh(b.vertices, b.faces, process=False)


def _foreground(png: Path) -> np.ndarray:
    """Boolean mask of pixels that differ from the background colour."""
    rgb = mpimg.imread(png)[..., :3]
    bg = np.array([int(BACKGROUND[i : i + 2], 16) / 255 for i in (1, 3, 5)])
    return np.abs(rgb - bg).max(-1) > 0.05


def test_grid_size_content_and_views(tmp_path: Path, body: trimesh.Trimesh) -> None:
    box = trimesh.creation.box((0.4, 0.4, 0.4))
    out = render_views([body, box], tmp_path / "grid.png", views=("front", "side"), panel_px=(200, 300))
    assert mpimg.imread(out).shape[:2] == (600, 400)
    fg = _foreground(out)
    front, side = fg[:300, :200], fg[:300, 200:]
    for panel in (front, side, fg[300:, :200]):
        assert 0.02 < panel.mean() < 0.5
    assert front.mean() > 1.5 * side.mean()  # arms out in the T-pose: much wider from the front
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.png"]  # no temporary leftovers


def test_views_are_right_handed_rotations() -> None:
    for view in VIEWS.values():
        r = view.rotation
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(VIEWS["side"].rotation[2], [1.0, 0.0, 0.0], atol=1e-12)  # camera at +x
    np.testing.assert_allclose(VIEWS["front"].rotation, yaw_view(0).rotation)


def test_strip_of_yaw_views_and_empty_mesh(tmp_path: Path, body: trimesh.Trimesh) -> None:
    views = [yaw_view(90.0 * k) for k in range(4)]
    out = render_views([body], tmp_path / "turn.png", views=views, panel_px=(100, 150))
    assert mpimg.imread(out).shape[:2] == (150, 400)
    empty = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64))
    out = render_views([empty, body], tmp_path / "empty.png", views=("front",), titles=["pred", "gt"])
    fg = _foreground(out)
    assert fg[30:480].mean() < 1e-3 < fg[510:].mean()  # blank panel (title band excluded), drawn one


def test_failed_render_leaves_nothing(
    tmp_path: Path, body: trimesh.Trimesh, monkeypatch: pytest.MonkeyPatch
) -> None:
    with pytest.raises(KeyError):
        render_views([body], tmp_path / "bad.png", views=("nowhere",))
    with pytest.raises(ValueError):
        render_views([body], tmp_path / "bad.png", titles=["a", "b"])

    def broken_savefig(self: Figure, fname: Path, **kwargs: object) -> None:
        Path(fname).write_bytes(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken_savefig)
    with pytest.raises(OSError, match="disk full"):
        render_views([body], tmp_path / "bad.png", views=("top",))
    assert list(tmp_path.iterdir()) == []
