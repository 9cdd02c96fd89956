"""A WebRTC viewer's feedback on its own encoder: REMB lowers the rate, PLI brings an IDR."""

from __future__ import annotations

import asyncio
from typing import Any

import numpy as np
import pytest

pytest.importorskip("aiortc", reason="aiortc (usvdash[video]) is not installed")

from aiortc.rtp import (  # noqa: E402
    RTCP_PSFB_APP,
    RTCP_PSFB_PLI,
    RtcpPsfbPacket,
    RtcpReceiverInfo,
    RtcpRrPacket,
    pack_remb_fci,
)

from usvdash.api.video.rtc_feedback import RateFollower, follow_receiver_feedback  # noqa: E402


def test_the_target_drops_at_once_and_climbs_back_slowly_within_floor_and_cap() -> None:
    rate = RateFollower(cap_bps=800_000, floor_bps=150_000, raise_after_s=3.0)
    assert rate.target_bps == 800_000
    assert rate.on_estimate(400_000, 0.0) == 400_000  # congestion: at once
    assert rate.on_estimate(380_000, 0.5) == 400_000  # within 15 %: no change (no churn)
    assert rate.on_estimate(2_000_000, 1.0) == 460_000  # up by 15 % at most
    assert rate.on_estimate(2_000_000, 2.0) == 460_000  # and not again within 3 s
    assert rate.on_estimate(2_000_000, 4.0) == 529_000
    for t in range(5, 40, 3):
        rate.on_estimate(2_000_000, float(t))
    assert rate.target_bps == 800_000  # never above the cap
    assert rate.on_estimate(10_000, 41.0) == 150_000  # never below the floor
    assert rate.set_cap(100_000) == 100_000  # a cap under the floor wins
    assert rate.set_cap(600_000) == 150_000  # the last estimate still holds under a new cap


def test_heavy_loss_cuts_the_target_by_half_the_loss_once_a_second_and_holds_the_raise() -> None:
    rate = RateFollower(cap_bps=800_000, raise_after_s=3.0)
    assert rate.on_loss(0.05, 0.0) == 800_000  # light loss: the delay-based estimate's business
    assert rate.on_loss(0.40, 0.5) == 640_000  # 40 % lost: x 0.8
    assert rate.on_loss(0.40, 1.0) == 640_000  # the same burst in the next report: not cut twice
    assert rate.on_loss(0.40, 1.6) == 512_000
    assert rate.on_estimate(2_000_000, 2.0) == 512_000  # no raise right after a cut
    assert rate.on_estimate(2_000_000, 4.7) == round(1.15 * 512_000)


def _report(ssrc: int, fraction_lost: int) -> RtcpReceiverInfo:
    return RtcpReceiverInfo(ssrc=ssrc, fraction_lost=fraction_lost, packets_lost=0, highest_sequence=0,
                            jitter=0, lsr=0, dlsr=0)


class FakeSender:
    """aiortc's sender as the hook sees it: its stream's ssrc and its RTCP handler."""

    def __init__(self) -> None:
        self._ssrc = 1234
        self.handled: list[Any] = []

    async def _handle_rtcp_packet(self, packet: Any) -> None:
        self.handled.append(packet)


def test_remb_for_this_stream_and_pli_reach_the_callbacks_and_aiortc_still_sees_every_packet() -> None:
    sender = FakeSender()
    estimates: list[int] = []
    lost: list[bool] = []
    losses: list[float] = []
    follow_receiver_feedback(sender, lambda bps, now_s: estimates.append(bps), lambda: lost.append(True),
                             lambda fraction, now_s: losses.append(fraction))
    packets = [
        RtcpPsfbPacket(fmt=RTCP_PSFB_APP, ssrc=1, media_ssrc=0, fci=pack_remb_fci(420_000, [1234])),
        RtcpPsfbPacket(fmt=RTCP_PSFB_APP, ssrc=1, media_ssrc=0, fci=pack_remb_fci(99_000, [999])),  # another
        RtcpPsfbPacket(fmt=RTCP_PSFB_APP, ssrc=1, media_ssrc=0, fci=b"not a remb"),
        RtcpPsfbPacket(fmt=RTCP_PSFB_PLI, ssrc=1, media_ssrc=1234),
        RtcpRrPacket(ssrc=1),
        RtcpRrPacket(ssrc=1, reports=[_report(999, 200), _report(1234, 64)]),  # 64/256 of ours lost
    ]

    async def feed() -> None:
        for packet in packets:
            await sender._handle_rtcp_packet(packet)

    asyncio.run(feed())
    assert estimates == [420_000]
    assert lost == [True]
    assert losses == [0.25]
    assert sender.handled == packets


def test_the_encoder_follows_a_lower_target_without_an_idr_and_gives_one_when_asked() -> None:
    pytest.importorskip("av", reason="PyAV (usvdash[video]) is not installed")
    from usvdash.video.encoder import H264Encoder

    enc = H264Encoder(bitrate_bps=1_500_000, gop_frames=300, framerate_hz=30.0, codec="libx264")
    assert not enc.set_target_bps(300_000)  # not open yet: it keeps the cap
    base = np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8)
    sizes, keys = [], []
    for k in range(90):
        if k == 40:
            assert enc.set_target_bps(300_000)
        if k == 80:
            enc.request_keyframe()
        sizes.append(len(enc.encode(np.roll(base, 3 * k, axis=1), k * 3000)))
        keys.append(enc.last_keyframe)
    assert [k for k, key in enumerate(keys) if key] == [0, 80]  # no IDR for the new target
    assert enc.target_bps == 300_000 and enc.bitrate_bps == 1_500_000
    before, after = np.mean(sizes[20:40]), np.mean(sizes[60:80])
    assert after < 0.5 * before, (before, after)
    assert enc.set_target_bps(5_000_000) and enc.target_bps == 1_500_000  # never above the cap
    enc.bitrate_bps = 800_000  # a new cap: the target goes with it
    assert enc.target_bps == 800_000
