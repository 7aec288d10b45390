"""``/static``: the viewer's own files only (an allow-list); its build files and the rest give 404."""

from __future__ import annotations

from pathlib import PurePosixPath

from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException
from starlette.responses import Response
from starlette.types import Scope

VIEWER_FILES = frozenset({"index.html", "viewer.css", "viewer.js"})
VENDOR_DIR = "vendor"  # the three.js modules that vendor.sh copies, loaded through the page's import map


def is_viewer_file(path: str) -> bool:
    """Whether ``path`` (relative to the static folder, normalised) is part of the viewer."""
    parts = PurePosixPath(path).parts
    vendored = len(parts) > 1 and parts[0] == VENDOR_DIR and ".." not in parts and path.endswith(".js")
    return path in VIEWER_FILES or vendored


class ViewerFiles(StaticFiles):
    """``StaticFiles`` that serves only ``is_viewer_file`` paths."""

    async def get_response(self, path: str, scope: Scope) -> Response:
        if not is_viewer_file(path):
            raise HTTPException(status_code=404)
        return await super().get_response(path, scope)
