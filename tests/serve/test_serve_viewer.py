"""The viewer page in headless Chromium: loads a mesh, draws it, plays a motion, changes the body
shape, keeps the console clean; driven by clicks and keys over the DevTools protocol, pauses, seeks
and plays on."""

from __future__ import annotations

import base64
import re
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import quote

import numpy as np
import pytest
from devtools import DevToolsPage, devtools_page
from fake_model import write_fake_model
from motions import arm_raise, json_motion, npz_motion
from serve_helpers import REPO, ServerProcess, call, need_tool
from skimage.io import imread

VENDOR = REPO / "ngif_serve" / "static" / "vendor" / "three" / "build" / "three.module.js"


def headless_chromium() -> list[str]:
    """The browser's command line up to its profile and URL (skips where it is missing)."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    need_tool(browser, "Debian chromium")
    need_tool(VENDOR, "vendored three.js (ngif_serve/static/vendor.sh)")
    return [
        str(browser),
        "--headless",
        "--no-sandbox",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--no-first-run",
        "--window-size=1200,800",
    ]


def chromium(tmp: Path, url: str, *mode: str) -> subprocess.CompletedProcess:
    flags = [
        f"--user-data-dir={tmp / 'profile'}",
        "--virtual-time-budget=20000",
        "--enable-logging=stderr",
        "--v=0",
    ]
    return subprocess.run(
        [*headless_chromium(), *flags, *mode, url], capture_output=True, text=True, timeout=120
    )


def console_lines(run: subprocess.CompletedProcess) -> list[str]:
    return [line for line in run.stderr.splitlines() if ":CONSOLE" in line]


@pytest.fixture
def page(tmp_path: Path) -> Iterator[DevToolsPage]:
    """A page to click in, in real time (no virtual time budget)."""
    with devtools_page(headless_chromium(), tmp_path / "profile") as browser:
        yield browser


@pytest.fixture(scope="module")
def page_url(server: ServerProcess) -> str:
    return f"http://127.0.0.1:{server.port}/?resolution=96&preset=Walk"


def test_page_and_assets_are_served(server: ServerProcess) -> None:
    html = call(server.port, "GET", "/").body.decode()
    assert "importmap" in html and "/static/viewer.js" in html and "http" not in html.split("<body")[0]
    assert call(server.port, "GET", "/static/viewer.js").status == 200


def test_viewer_loads_a_mesh_with_a_clean_console(
    server: ServerProcess, page_url: str, tmp_path: Path
) -> None:
    run = chromium(tmp_path, page_url, "--dump-dom")
    body = re.search(r"<body[^>]*>", run.stdout)
    assert body, run.stdout[-2000:]
    assert 'data-state="loaded"' in body.group(0) and 'data-errors="0"' in body.group(0), body.group(0)
    assert console_lines(run) == []
    assert any(r.get("path") == "/animate" and r.get("status") == 200 for r in server.log_records())


@pytest.mark.slow
def test_screenshot_shows_the_body(page_url: str, tmp_path: Path) -> None:
    shot = tmp_path / "viewer.png"
    run = chromium(tmp_path, page_url, f"--screenshot={shot}")
    assert shot.exists(), run.stderr[-2000:]
    assert console_lines(run) == []
    image = imread(shot)[:, :, :3].astype(int)
    view = image[:, 320:]  # right of the control panel
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    skin = (r - b > 25) & (r > g) & (g > b)  # the mesh's warm material against the grey-blue scene
    assert skin.mean() > 0.03, f"only {skin.mean():.3%} of the view shows the mesh"
    assert image.std() > 10  # not blank


def test_viewer_plays_a_motion_through_every_frame(server: ServerProcess, tmp_path: Path) -> None:
    """The motion control's path (a file's bytes → POST /animate/sequence → animated GLB) with the
    motion given as a data: URL; playback shows each of its frames in turn."""
    motion = base64.b64encode(json_motion(arm_raise(4), 4)).decode()
    url = f"http://127.0.0.1:{server.port}/?resolution=64&motion=" + quote(
        f"data:application/json;base64,{motion}", safe=""
    )
    run = chromium(tmp_path, url, "--dump-dom")
    body = re.search(r"<body[^>]*>", run.stdout)
    assert body, run.stdout[-2000:]
    attributes = dict(re.findall(r'data-([\w-]+)="([^"]*)"', body.group(0)))
    assert attributes["errors"] == "0" and attributes["motion-frames"] == "4", body.group(0)
    assert attributes["motion-state"] == "playing" and attributes["motion-seen"] == "4", body.group(0)
    assert console_lines(run) == []
    assert any(r.get("path") == "/animate/sequence" and r.get("status") == 200 for r in server.log_records())


SHOWN = "Number(document.body.dataset.motionFrame)"  # the frame whose mesh the scene shows
STATE = "document.body.dataset.motionState"


def test_play_pause_and_the_frame_slider(server: ServerProcess, page: DevToolsPage, tmp_path: Path) -> None:
    """An AMASS .npz chosen in the Motion control, then clicks and keys: pause holds the shown frame,
    the slider (mouse and arrow keys) shows the frame it is moved to, play moves on again."""
    poses = arm_raise(4)
    poses[:, 0] = np.pi / 2  # standing z-up, as AMASS
    motion = tmp_path / "raise.npz"
    motion.write_bytes(npz_motion(poses=poses, mocap_framerate=np.array(4.0)))  # 0.25 s per frame
    page.navigate(f"http://127.0.0.1:{server.port}/?resolution=64")
    page.wait_for("document.body.dataset.state === 'loaded'")
    page.choose_file("#motion-file", motion)
    page.wait_for("document.body.dataset.motionSeen", until=lambda seen: seen == "4")  # played through
    assert page.evaluate(STATE) == "playing" and page.evaluate("document.body.dataset.motionFrames") == "4"

    page.click("#motion-play")
    assert page.evaluate(STATE) == "paused"
    held = page.evaluate(SHOWN)
    time.sleep(1.0)  # four frame steps
    assert page.evaluate(SHOWN) == held

    for at, frame in ((0.98, 3), (0.02, 0)):  # the slider's right and left ends
        page.click("#motion-frame", at)
        page.wait_for(SHOWN, 10, lambda shown, frame=frame: shown == frame)
    page.press("ArrowRight")
    page.press("ArrowRight")
    page.wait_for(SHOWN, 10, lambda shown: shown == 2)
    time.sleep(0.75)
    assert page.evaluate(SHOWN) == 2 and page.evaluate(STATE) == "paused"
    assert page.evaluate("document.getElementById('motion-label').textContent") == "3/4"

    page.click("#motion-play")
    assert page.evaluate(STATE) == "playing"
    page.wait_for(SHOWN, 10, lambda shown: shown != 2)  # on from frame 2
    assert page.problems == []


def test_a_shape_slider_requests_new_betas_and_shows_the_warning(model_dir: Path, tmp_path: Path) -> None:
    """The β sliders start at the model's subject's betas (from ``GET /v2/models/ngif``); moving β3
    (``?beta3=1``: the slider's input event) re-requests the mesh with the subject's betas but β3,
    and the status line shows the server's ``X-Ngif-Betas-Outside-Training`` (β3 only)."""
    model = write_fake_model(model_dir / "viewer_subject.onnx", default_betas=(1.5, -2.0) + (0.0,) * 8)
    srv = ServerProcess(tmp_path, "--model", str(model))
    try:
        run = chromium(tmp_path, f"http://127.0.0.1:{srv.port}/?resolution=64&beta3=1", "--dump-dom")
        records = srv.log_records()
    finally:
        srv.stop()
    body = re.search(r"<body[^>]*>", run.stdout)
    assert body, run.stdout[-2000:]
    attributes = dict(re.findall(r'data-([\w-]+)="([^"]*)"', body.group(0)))
    assert attributes["errors"] == "0" and attributes["meshes"] == "2", body.group(0)
    assert attributes["betas-outside"] == "2", body.group(0)  # β1, β2: the subject's, so inside
    shape = re.search(r'<div id="shape">(.*?)</div>', run.stdout, re.S)
    assert shape and re.findall(r"<output>([^<]*)</output>", shape.group(1)) == ["1.5", "-2", "1"]
    status = re.search(r'<p id="status"[^>]*>([^<]*)</p>', run.stdout)
    assert status and "β3 outside the body shapes" in status.group(1), run.stdout[-2000:]
    assert console_lines(run) == []
    assert [r["status"] for r in records if r.get("path") == "/animate"] == [200, 200]
