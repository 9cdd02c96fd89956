"""The uvicorn options that belong to the API's security, shared by ``usvdash serve`` and the tests."""

from __future__ import annotations

from typing import Any

from usvdash.config import Settings


def uvicorn_options(settings: Settings) -> dict[str, Any]:
    """Proxy headers (``X-Forwarded-For``/``-Proto``) are believed only from ``api.trusted_proxies``.

    uvicorn's own default trusts them from 127.0.0.1, which let any local process pick its
    client address per request (and so slip past the wrong-token throttle).
    """
    api = settings.api
    proxies = list(api.trusted_proxies)
    return {
        "proxy_headers": bool(proxies),
        "forwarded_allow_ips": proxies or [],
        "ws_per_message_deflate": False,
        "ws_max_size": max(api.max_message_bytes * 4, 65536),
        "server_header": False,
    }
