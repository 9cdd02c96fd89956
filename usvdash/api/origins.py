"""Who this server is, as a browser sees it: its own origin and the Host names it answers to.

Used by the Host check, the CSRF check and the WebSocket Origin check, so all three agree.
An origin is compared as (scheme, host, port), with the scheme's default port filled in.
"""

from __future__ import annotations

from urllib.parse import urlsplit

from starlette.types import Scope

DEFAULT_PORTS = {"http": 80, "https": 443}
LOCAL_NAMES = ("localhost", "127.0.0.1", "::1")


def _header(scope: Scope, name: bytes) -> str | None:
    for key, value in scope.get("headers", ()):
        if key == name:
            return value.decode("latin-1")
    return None


def page_scheme(scope: Scope) -> str:
    """``http`` or ``https``: a WebSocket's ws/wss mapped to the scheme of the page that opened it."""
    scheme = str(scope.get("scheme", "http"))
    return {"ws": "http", "wss": "https"}.get(scheme, scheme)


def split_host(host: str) -> tuple[str, int | None]:
    """``"example.org:8000"`` -> ``("example.org", 8000)``; IPv6 brackets removed; bad port -> -1."""
    host = host.strip().lower()
    if host.startswith("["):
        name, _, rest = host[1:].partition("]")
        port_text = rest[1:] if rest.startswith(":") else ""
    elif host.count(":") == 1:
        name, _, port_text = host.partition(":")
    else:
        name, port_text = host, ""
    if not port_text:
        return name, None
    return name, int(port_text) if port_text.isdigit() and int(port_text) < 65536 else -1


def own_origin(scope: Scope) -> tuple[str, str, int] | None:
    """This server's origin as the request addressed it (scheme, host, port), or None without Host."""
    host = _header(scope, b"host")
    if not host:
        return None
    scheme = page_scheme(scope)
    name, port = split_host(host)
    return scheme, name, DEFAULT_PORTS.get(scheme, 0) if port is None else port


def parse_origin(origin: str) -> tuple[str, str, int] | None:
    """An Origin header as (scheme, host, port); None for ``null`` or anything malformed."""
    try:
        parts = urlsplit(origin.strip())
        port = parts.port
    except ValueError:
        return None
    if (parts.scheme not in DEFAULT_PORTS or not parts.hostname or parts.path not in ("", "/")
            or parts.username is not None or parts.query or parts.fragment):
        return None
    return parts.scheme, parts.hostname.lower(), DEFAULT_PORTS[parts.scheme] if port is None else port


def origin_ok(scope: Scope, extra_origins: list[str]) -> tuple[bool, str | None]:
    """Whether the request's Origin header (if any) is this server's page or a configured origin.

    Returns ``(allowed, origin_header)``; a request without Origin is allowed here (callers decide).
    """
    origin = _header(scope, b"origin")
    if origin is None:
        return True, None
    parsed = parse_origin(origin)
    if parsed is None:
        return False, origin
    if parsed == own_origin(scope):
        return True, origin
    return any(parsed == parse_origin(extra) for extra in extra_origins), origin


def allowed_host_names(bound_host: str, extra: list[str]) -> frozenset[str]:
    """The Host names answered: the bound address (unless a wildcard), the loopback names, ``extra``."""
    names = {*LOCAL_NAMES, *(split_host(h)[0] for h in extra)}
    if bound_host not in ("0.0.0.0", "::", ""):
        names.add(split_host(bound_host)[0])
    return frozenset(names)
