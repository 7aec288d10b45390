"""A headless Chromium page driven over the DevTools protocol (its websocket): real mouse clicks,
key presses and file choices, page state read back with ``evaluate``, console problems collected."""

from __future__ import annotations

import json
import subprocess
import time
import urllib.request
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from websockets.sync.client import ClientConnection, connect

_BAD_LEVELS = ("warning", "error")


def _problem(message: dict[str, Any]) -> bool:
    """An uncaught exception, a console warning or error, or a browser log one (failed loads, …)."""
    method, params = message.get("method"), message.get("params", {})
    return (
        method == "Runtime.exceptionThrown"
        or (method == "Runtime.consoleAPICalled" and params["type"] in _BAD_LEVELS)
        or (method == "Log.entryAdded" and params["entry"]["level"] in _BAD_LEVELS)
    )


@contextmanager
def devtools_page(browser: list[str], profile: Path) -> Iterator[DevToolsPage]:
    """``browser`` (its command line up to the URL) started on about:blank with ``profile``, its
    page connected; stopped on exit."""
    active = profile / "DevToolsActivePort"
    process = subprocess.Popen(
        [*browser, f"--user-data-dir={profile}", "--remote-debugging-port=0", "about:blank"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        end = time.monotonic() + 60
        while not (active.exists() and active.read_text().count("\n")):
            assert process.poll() is None and time.monotonic() < end, "Chromium did not start"
            time.sleep(0.1)
        port = active.read_text().split()[0]
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as reply:
            (target,) = (t for t in json.load(reply) if t["type"] == "page")
        with connect(target["webSocketDebuggerUrl"], max_size=None) as socket:
            yield DevToolsPage(socket)
    finally:
        process.terminate()
        process.wait(timeout=30)


class DevToolsPage:
    """One page's protocol session; ``problems`` gathers what its console would show as wrong."""

    def __init__(self, socket: ClientConnection) -> None:
        self.socket = socket
        self.problems: list[str] = []  # exceptions, console and log warnings or errors (JSON, cut)
        self._id = 0
        for domain in ("Page", "Runtime", "Log", "DOM"):
            self.send(f"{domain}.enable")

    def send(self, method: str, **params: Any) -> dict[str, Any]:
        """The result of one protocol command (events read meanwhile: their problems kept)."""
        self._id += 1
        self.socket.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            message = json.loads(self.socket.recv(timeout=60))
            if _problem(message):
                self.problems.append(json.dumps(message["params"])[:500])
            if message.get("id") == self._id:
                assert "error" not in message, message["error"]
                return message["result"]

    def evaluate(self, expression: str) -> Any:
        result = self.send("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        assert "exceptionDetails" not in result, result["exceptionDetails"]
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout: float = 60, until: Callable[[Any], bool] = bool) -> Any:
        """The value of ``expression`` once ``until`` holds for it, polled every 50 ms."""
        end = time.monotonic() + timeout
        while not until(value := self.evaluate(expression)):
            assert time.monotonic() < end, f"{expression} is still {value!r} after {timeout} s"
            time.sleep(0.05)
        return value

    def navigate(self, url: str) -> None:
        self.send("Page.navigate", url=url)
        self.wait_for("document.readyState === 'complete'")

    def choose_file(self, selector: str, path: Path) -> None:
        """Choose ``path`` in the file input ``selector``, as the file dialog would."""
        root = self.send("DOM.getDocument")["root"]["nodeId"]
        node = self.send("DOM.querySelector", nodeId=root, selector=selector)["nodeId"]
        self.send("DOM.setFileInputFiles", nodeId=node, files=[str(path)])

    def click(self, selector: str, at: float = 0.5) -> None:
        """A left click on ``selector`` (scrolled into view), ``at`` its width from the left."""
        box = self.evaluate(
            f"(() => {{ const e = document.querySelector({json.dumps(selector)});"
            " e.scrollIntoView({block: 'center'}); const r = e.getBoundingClientRect();"
            " return [r.left, r.top, r.width, r.height]; })()"
        )
        x, y = box[0] + at * box[2], box[1] + box[3] / 2
        for kind in ("mousePressed", "mouseReleased"):
            self.send("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)

    def press(self, key: str) -> None:
        """One key press (``ArrowLeft``, ``ArrowRight``, …) on the focused element."""
        code = {"ArrowLeft": 37, "ArrowRight": 39}[key]
        for kind in ("rawKeyDown", "keyUp"):
            self.send("Input.dispatchKeyEvent", type=kind, key=key, code=key, windowsVirtualKeyCode=code)
