"""Where the browser tests put their screenshots: an untracked folder unless asked otherwise.

``USVDASH_SCREENSHOT_DIR`` (default ``out/screenshots`` in the checkout, which git ignores) gets one
PNG per check, named after it, for a person to look at. The README's picture
(``docs/img/dashboard.png``) is written only when ``USVDASH_README_SCREENSHOT=1``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
README_SCREENSHOT = REPO / "docs" / "img" / "dashboard.png"


def screenshot_dir() -> Path:
    folder = Path(os.environ.get("USVDASH_SCREENSHOT_DIR") or REPO / "out" / "screenshots")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def shot(page: Any, name: str) -> Path:
    """A full-window PNG of ``page`` as ``<screenshot_dir>/<name>.png``; returns its path."""
    path = screenshot_dir() / f"{name}.png"
    page.screenshot(path=str(path))
    assert path.stat().st_size > 10_000, f"screenshot {path} is nearly empty"
    return path


def readme_shot(page: Any) -> Path | None:
    """The README's picture, only when ``USVDASH_README_SCREENSHOT=1`` asks for it."""
    if os.environ.get("USVDASH_README_SCREENSHOT") != "1":
        return None
    page.screenshot(path=str(README_SCREENSHOT))
    return README_SCREENSHOT
