"""The WebRTC settings and the server's host ICE candidates (usvdash.api.video.rtc_ice)."""

from __future__ import annotations

from typing import Any

import pytest

from usvdash.config import load_settings
from usvdash.errors import ConfigError

ice = pytest.importorskip("aioice.ice", reason="WebRTC needs aiortc: pip install -e '.[dev]'")


def test_named_host_addresses_replace_aioices_choice_and_an_empty_list_restores_it() -> None:
    from usvdash.api.video import rtc_ice
    from usvdash.api.video.rtc_ice import use_host_addresses

    before = rtc_ice._chosen  # a server started earlier in this process may have named some
    own = (rtc_ice._original or ice.get_host_addresses)(use_ipv4=True, use_ipv6=True)  # aioice's choice
    try:
        use_host_addresses(["127.0.0.1", "::1"])
        assert ice.get_host_addresses(use_ipv4=True, use_ipv6=False) == ["127.0.0.1"]
        assert ice.get_host_addresses(use_ipv4=True, use_ipv6=True) == ["127.0.0.1", "::1"]
        with pytest.raises(ValueError):
            use_host_addresses(["boat.local"])
        use_host_addresses([])
        assert ice.get_host_addresses(use_ipv4=True, use_ipv6=True) == own
    finally:
        use_host_addresses(before)
    assert "127.0.0.1" not in own  # aioice's own rule: no loopback host candidate


@pytest.mark.parametrize(("key", "value", "match"), [
    ("api.webrtc.host_addresses", ["boat.local"], "host_addresses must be IP addresses, got 'boat.local'"),
    ("api.webrtc.ice_servers", [{"urls": ["http://stun.example.org"]}], "must start with stun:, turn: or turns:"),
    ("api.webrtc.bitrate_bps", 5_000_000, r"bitrate_bps \(5000000\) must be <= max_bitrate_bps"),
])
def test_bad_webrtc_settings_name_the_field(key: str, value: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        overrides: dict[str, Any] = {key: value}
        load_settings(**overrides)
