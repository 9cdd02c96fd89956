"""What a WebRTC viewer's browser says about its link, applied to that viewer's encoder.

aiortc packetizes the H.264 that ``TrackerVideoTrack`` encodes itself, so the browser's feedback,
which aiortc applies only to encoders of its own, must reach that encoder here:

- REMB (the receiver's estimated maximum bit rate): the encoder's target follows it, never above
  the viewer's cap (``RateFollower``), so a link slower than the cap gets a stream it can carry
  instead of a queue that grows until nothing is painted;
- receiver reports' loss: above 10 % the target drops by half the loss (the loss-based half of
  Google's congestion control, GCC): a drop-tail queue that stays full has a flat delay, which
  REMB's delay-based estimate cannot see, while NACK retransmissions add to the load;
- PLI / FIR (the receiver lost a picture): the next frame is an IDR, so the picture comes back now,
  not at the next GOP.

The hook wraps the sender's RTCP handler (``RTCRtpSender._handle_rtcp_packet``, which aiortc's
DTLS transport calls per packet), and aiortc's own handling still runs after it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

from aiortc.rtp import (
    RTCP_PSFB_APP,
    RTCP_PSFB_FIR,
    RTCP_PSFB_PLI,
    RtcpPsfbPacket,
    RtcpRrPacket,
    RtcpSrPacket,
    unpack_remb_fci,
)

log = logging.getLogger(__name__)


@dataclass
class RateFollower:
    """The encoder's target bit rate from the receiver's estimates: down at once, up slowly.

    A new estimate below ``DOWN`` x the target lowers it at once (congestion: the queue grows every
    second it is not lowered); one above the target raises it, at most every ``raise_after_s`` and
    by at most ``UP`` x (the estimate probes upward; a jump back to the cap would refill the queue).
    The target stays within ``[floor_bps, cap_bps]``.
    """

    cap_bps: int
    floor_bps: int = 150_000
    raise_after_s: float = 3.0
    target_bps: int = 0
    estimate_bps: int | None = None
    _raised_s: float = field(default=-1e9, init=False, repr=False)  # the last raise, monotonic s
    _cut_s: float = field(default=-1e9, init=False, repr=False)  # the last loss cut

    DOWN = 0.85
    UP = 1.15
    LOSS_CUT = 0.10  # GCC: above 10 % loss, rate x (1 - loss / 2)

    def __post_init__(self) -> None:
        self.target_bps = self.target_bps or self.cap_bps

    def set_cap(self, cap_bps: int) -> int:
        """The operator's cap: the target starts again from it (the estimate, if lower, still holds)."""
        self.cap_bps = int(cap_bps)
        self.target_bps = self._clamp(min(self.cap_bps, self.estimate_bps or self.cap_bps))
        return self.target_bps

    def on_estimate(self, estimate_bps: int, now_s: float) -> int:
        """The target after one REMB."""
        self.estimate_bps = int(estimate_bps)
        wanted = self._clamp(self.estimate_bps)
        if wanted < self.DOWN * self.target_bps:
            self.target_bps = wanted
        elif wanted > self.target_bps and now_s - self._raised_s >= self.raise_after_s:
            self.target_bps = self._clamp(min(wanted, round(self.UP * self.target_bps)))
            self._raised_s = now_s
        return self.target_bps

    def on_loss(self, fraction_lost: float, now_s: float) -> int:
        """The target after one receiver report (``fraction_lost`` 0..1 since the last report); cut at
        most once a second, so one burst of loss seen in several reports is not cut for twice."""
        if fraction_lost > self.LOSS_CUT and now_s - self._cut_s >= 1.0:
            self.target_bps = self._clamp(round(self.target_bps * (1.0 - 0.5 * fraction_lost)))
            self._cut_s = now_s
            self._raised_s = now_s  # and no raise for a while after it
        return self.target_bps

    def _clamp(self, bps: int) -> int:
        return max(min(int(bps), self.cap_bps), min(self.floor_bps, self.cap_bps))


def follow_receiver_feedback(sender: Any, on_estimate: Callable[[int, float], None],
                             on_picture_lost: Callable[[], None],
                             on_loss: Callable[[float, float], None] = lambda fraction, now_s: None) -> None:
    """Call ``on_estimate(bps, now_s)`` for each REMB naming ``sender``'s stream, ``on_loss(fraction,
    now_s)`` for each receiver report on it, ``on_picture_lost()`` for each PLI or FIR; aiortc's
    handling of every packet runs as before."""
    handle: Callable[[Any], Awaitable[None]] = sender._handle_rtcp_packet

    async def _handle(packet: Any) -> None:
        if isinstance(packet, (RtcpRrPacket, RtcpSrPacket)):
            for report in packet.reports:
                if report.ssrc == sender._ssrc:
                    on_loss(report.fraction_lost / 256.0, time.monotonic())
        elif isinstance(packet, RtcpPsfbPacket):
            try:
                if packet.fmt in (RTCP_PSFB_PLI, RTCP_PSFB_FIR):
                    on_picture_lost()
                elif packet.fmt == RTCP_PSFB_APP:
                    bitrate, ssrcs = unpack_remb_fci(packet.fci)
                    if sender._ssrc in ssrcs:
                        on_estimate(int(bitrate), time.monotonic())
            except ValueError:  # not a REMB (another application's feedback)
                pass
            except Exception:  # a bug here must not stop aiortc's own handling
                log.exception("WebRTC receiver feedback")
        await handle(packet)

    sender._handle_rtcp_packet = _handle


__all__ = ["RateFollower", "follow_receiver_feedback"]
