"""The server's host ICE candidates: aioice's own choice, or the addresses ``api.webrtc.host_addresses`` names.

aioice offers a host candidate on every interface address except 127.0.0.1 and ::1 (loopback is no
host candidate in RFC 8445) and has no setting for that. A server whose browser reaches it only over
loopback (a single machine without a network, a test) or only on one of several interfaces names
its addresses instead: then aioice's gathering function is wrapped to return exactly those. The
wrap is process-wide and set once; an empty list gives aioice's own choice back.
"""

from __future__ import annotations

import ipaddress
from collections.abc import Callable, Sequence

_chosen: tuple[str, ...] = ()
_original: Callable[..., list[str]] | None = None


def use_host_addresses(addresses: Sequence[str]) -> None:
    """Gather host candidates on ``addresses`` only (validated IPs); ``()`` restores aioice's choice."""
    global _chosen, _original
    import aioice.ice as ice

    for address in addresses:
        ipaddress.ip_address(address)  # ValueError for anything else
    _chosen = tuple(addresses)
    if _original is None:
        _original = ice.get_host_addresses
        ice.get_host_addresses = _host_addresses


def _host_addresses(use_ipv4: bool, use_ipv6: bool) -> list[str]:
    if not _chosen:
        assert _original is not None
        return _original(use_ipv4=use_ipv4, use_ipv6=use_ipv6)
    return [a for a in _chosen if (use_ipv6 if ":" in a else use_ipv4)]
