"""The WebRTC viewers of one server: an answer to each page's offer, a peer and an encoder per viewer.

Signalling is one authenticated request (``POST /api/webrtc/offer``, usvdash/api/webrtc_routes.py):
the page sends its offer with its ICE candidates gathered, the server answers with its own, and the
media flow is DTLS-SRTP between the two (no unauthenticated media endpoint exists). Only H.264 is
offered back (the track hands aiortc H.264 packets); a browser without it gets a 422 and uses the
JPEG socket. A peer ends when its connection fails or closes, when it does not connect within
``CONNECT_TIMEOUT_S``, when its viewer logs out, and when the server stops.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import logging
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from aiortc import RTCConfiguration, RTCIceServer, RTCPeerConnection, RTCRtpSender, RTCSessionDescription

from usvdash.api.video.rtc_feedback import follow_receiver_feedback
from usvdash.api.video.rtc_ice import use_host_addresses
from usvdash.api.video.rtc_track import SharedDecoder, TrackerVideoTrack
from usvdash.config import VideoSettings, WebRtcSettings
from usvdash.pipeline.telemetry import TelemetryBus

log = logging.getLogger(__name__)
CONNECT_TIMEOUT_S = 20.0
_ids = itertools.count(1)


class OfferRefused(ValueError):
    """The offer cannot be answered (bad SDP, no H.264); the message names the reason."""


class TooManyPeers(RuntimeError):
    pass


class NoPath(RuntimeError):
    """The server cannot offer any address: WebRTC cannot work until the settings give one."""


@dataclass(eq=False)
class RtcPeer:
    peer_id: str
    client_id: str
    pc: RTCPeerConnection
    track: TrackerVideoTrack
    created_s: float = field(default_factory=time.monotonic)

    def describe(self) -> dict[str, Any]:
        c = self.track.counts
        age_s = max(1e-6, time.monotonic() - self.created_s)
        return {"peer_id": self.peer_id, "state": self.pc.connectionState,
                "max_bitrate_bps": self.track.encoder.bitrate_bps, "target_bitrate_bps": self.track.encoder.target_bps,
                "estimate_bps": self.track.rate.estimate_bps, "pictures_lost": c.pictures_lost,
                "encoder": self.track.encoder.codec_name,
                "frames": c.frames, "bytes": c.bytes, "keyframes": c.keyframes, "last_seq": c.last_seq,
                "encode_ms_mean": round(1e3 * c.encode_s / c.frames, 2) if c.frames else None,
                "age_s": round(age_s, 2)}


class RtcPeers:
    """Every WebRTC viewer; ``bus_of()`` is the loop's bus (read per offer: the loop starts later)."""

    def __init__(self, settings: WebRtcSettings, video: VideoSettings, bus_of: Callable[[], TelemetryBus]) -> None:
        self.settings, self.video = settings, video
        self._bus_of = bus_of
        self.peers: dict[str, RtcPeer] = {}
        self.decoder = SharedDecoder()
        if settings.host_addresses:
            use_host_addresses(settings.host_addresses)

    def ice_servers(self) -> list[dict[str, Any]]:
        """The STUN/TURN servers as the browser's ``RTCConfiguration.iceServers`` takes them."""
        return [s.model_dump(exclude_none=True) for s in self.settings.ice_servers]

    async def answer(self, client_id: str, sdp: str) -> tuple[RtcPeer, str]:
        """A new peer for ``client_id`` from its offer; returns it and the answer's SDP."""
        if len(self.peers) >= self.settings.max_peers:
            raise TooManyPeers(f"{len(self.peers)} WebRTC viewers already (api.webrtc.max_peers); "
                               "use the JPEG video or close another viewer")
        config = RTCConfiguration(iceServers=[RTCIceServer(urls=s.urls, username=s.username,
                                                           credential=s.credential)
                                              for s in self.settings.ice_servers])
        pc = RTCPeerConnection(config)
        track = TrackerVideoTrack(self._bus_of(), self.decoder, bitrate_bps=self.settings.bitrate_bps,
                                  gop_frames=self.video.gop_frames, framerate_hz=self.video.framerate_hz,
                                  codec=self.video.encoder)
        peer = RtcPeer(f"rtc{next(_ids)}-{secrets.token_hex(4)}", client_id, pc, track)
        try:
            await self._negotiate(peer, sdp)
        except Exception as exc:
            track.stop()
            await pc.close()
            if isinstance(exc, (OfferRefused, NoPath)):
                raise
            raise OfferRefused(f"sdp: the offer cannot be answered ({exc})") from None
        self.peers[peer.peer_id] = peer
        asyncio.create_task(self._watch(peer))
        return peer, pc.localDescription.sdp

    async def _negotiate(self, peer: RtcPeer, sdp: str) -> None:
        pc, track = peer.pc, peer.track

        @pc.on("datachannel")
        def _channel(channel: Any) -> None:
            track.channel = channel

        @pc.on("connectionstatechange")
        async def _state() -> None:
            if pc.connectionState in ("failed", "closed"):
                await self.close(peer.peer_id)

        # Made before the offer is read, so that the offer's video section takes this transceiver and
        # its codecs are negotiated with these preferences (aiortc does it in setRemoteDescription).
        transceiver = pc.addTransceiver(track, direction="sendonly")
        follow_receiver_feedback(transceiver.sender, track.on_estimate, track.on_picture_lost, track.on_loss)
        transceiver.setCodecPreferences(
            [c for c in RTCRtpSender.getCapabilities("video").codecs if c.mimeType in ("video/H264", "video/rtx")])
        await pc.setRemoteDescription(RTCSessionDescription(sdp=sdp, type="offer"))
        if transceiver.mid is None:
            raise OfferRefused("sdp: the offer has no video to receive (addTransceiver('video', recvonly))")
        await pc.setLocalDescription(await pc.createAnswer())
        if "H264" not in pc.localDescription.sdp:
            raise OfferRefused("sdp: the browser offers no H.264 (Constrained Baseline); use the JPEG video")
        if "a=candidate:" not in pc.localDescription.sdp:
            raise NoPath("this server has no ICE candidate to offer (no network interface but loopback): set"
                         " api.webrtc.host_addresses or api.webrtc.ice_servers (docs/hardware.md)")

    async def _watch(self, peer: RtcPeer) -> None:
        """A peer that does not connect in time is closed (its ICE found no path)."""
        deadline = time.monotonic() + CONNECT_TIMEOUT_S
        while peer.peer_id in self.peers and time.monotonic() < deadline:
            if peer.pc.connectionState == "connected":
                return
            await asyncio.sleep(0.5)
        if peer.peer_id in self.peers and peer.pc.connectionState != "connected":
            log.info("WebRTC peer %s did not connect in %.0f s", peer.peer_id, CONNECT_TIMEOUT_S)
            await self.close(peer.peer_id)

    def get(self, client_id: str, peer_id: str) -> RtcPeer:
        """The caller's own peer; KeyError for an unknown one or another viewer's."""
        peer = self.peers.get(peer_id)
        if peer is None or peer.client_id != client_id:
            raise KeyError(peer_id)
        return peer

    def set_bitrate(self, client_id: str, peer_id: str, bitrate_bps: int) -> RtcPeer:
        if bitrate_bps > self.settings.max_bitrate_bps:
            raise ValueError(f"max_bitrate_bps must be <= {self.settings.max_bitrate_bps} (api.webrtc."
                             f"max_bitrate_bps), got {bitrate_bps}")
        peer = self.get(client_id, peer_id)
        peer.track.set_cap(bitrate_bps)  # the next frame is an IDR at the new rate
        return peer

    async def close(self, peer_id: str) -> None:
        peer = self.peers.pop(peer_id, None)
        if peer is None:
            return
        peer.track.stop()
        with contextlib.suppress(Exception):
            await peer.pc.close()

    async def close_client(self, client_id: str) -> int:
        ids = [p.peer_id for p in self.peers.values() if p.client_id == client_id]
        for peer_id in ids:
            await self.close(peer_id)
        return len(ids)

    async def close_all(self) -> None:
        for peer_id in list(self.peers):
            await self.close(peer_id)
