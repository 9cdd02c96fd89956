"""The chart's tile URL template (``api.chart_tiles``): checked once, and the one origin it fetches.

The page's Content-Security-Policy lets images come from this origin only, and only when a
template is configured; without one the chart fetches nothing.
"""

from __future__ import annotations

from urllib.parse import urlsplit

PLACEHOLDERS = ("{z}", "{x}", "{y}")


def tile_origin(template: str) -> str:
    """``scheme://host[:port]`` of a tile URL template such as ``https://tile.openstreetmap.org/{z}/{x}/{y}.png``.

    Raises:
        ValueError: not http(s), no host, or a placeholder missing.
    """
    parts = urlsplit(template)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        raise ValueError(f"must be an http(s) URL template with a host, got {template!r}")
    if any(c in parts.netloc for c in "{}* ;'\""):
        raise ValueError(f"the host may not hold placeholders, wildcards or quotes, got {parts.netloc!r}")
    missing = [p for p in PLACEHOLDERS if p not in template]
    if missing:
        raise ValueError(f"needs the placeholders {', '.join(PLACEHOLDERS)}; "
                         f"{', '.join(missing)} missing in {template!r}")
    return f"{parts.scheme}://{parts.netloc}"
