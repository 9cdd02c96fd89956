"""WebRTC signalling and media against a real server: an aiortc peer on loopback plays as the page does.

The peer sends the page's offer (video recvonly + the ``meta`` data channel) through the authenticated
route, receives H.264 over DTLS-SRTP and the per-frame metadata, and matches the two by RTP timestamp.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import Iterator
from typing import Any

import cv2
import httpx
import numpy as np
import pytest

from tests.integration.conftest import OPERATOR, VIEWER, LiveServer, _serve
from usvdash.pipeline.encode import decode_video_message

aiortc = pytest.importorskip("aiortc", reason="WebRTC needs aiortc: pip install -e '.[dev]'")


@pytest.fixture(scope="module")
def rtc_server() -> Iterator[LiveServer]:
    yield from _serve(sim_speed=1.0, **{"api.webrtc.host_addresses": ["127.0.0.1"]})


async def _offer(pc: Any) -> str:
    pc.addTransceiver("video", direction="recvonly")
    await pc.setLocalDescription(await pc.createOffer())
    return str(pc.localDescription.sdp)


async def _watch(base_url: str, token: str, seconds: float, *, bitrate_bps: int | None = None,
                 keep: dict[int, bytes] | None = None) -> dict[str, Any]:
    """Play ``seconds`` of video as the page does; frames' pts (RTP clock) and the metadata by pts."""
    pc = aiortc.RTCPeerConnection()
    channel = pc.createDataChannel("meta", ordered=False)
    metas: dict[int, dict[str, Any]] = {}
    channel.on("message", lambda text: metas.__setitem__(json.loads(text)["pts"], json.loads(text)))
    sdp = await _offer(pc)
    frames: list[tuple[int, np.ndarray]] = []
    async with httpx.AsyncClient(base_url=base_url, headers={"Authorization": f"Bearer {token}"},
                                 timeout=10) as client:
        r = await client.post("/api/webrtc/offer", json={"type": "offer", "sdp": sdp})
        assert r.status_code == 200, r.text
        answer = r.json()
        await pc.setRemoteDescription(aiortc.RTCSessionDescription(answer["sdp"], "answer"))
        if bitrate_bps is not None:
            r = await client.put(f"/api/webrtc/{answer['peer_id']}/bitrate", json={"max_bitrate_bps": bitrate_bps})
            assert r.status_code == 200, r.text
        track = None
        for _ in range(100):
            receivers = [t.receiver for t in pc.getTransceivers() if t.kind == "video"]
            if receivers and receivers[0].track is not None:
                track = receivers[0].track
                break
            await asyncio.sleep(0.05)
        assert track is not None
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            frame = await asyncio.wait_for(track.recv(), 10)
            frames.append((int(frame.pts), frame.to_ndarray(format="bgr24")))
        peer = (await client.get(f"/api/webrtc/{answer['peer_id']}")).json()
    await pc.close()
    return {"frames": frames, "metas": metas, "peer": peer, "state": pc.connectionState}


def _origin(frames: list[tuple[int, np.ndarray]], metas: dict[int, Any]) -> int:
    """The page's rule (web/js/webrtc.js): the RTP offset most frames agree on."""
    votes: dict[int, int] = {}
    for rtp, _ in frames[:10]:
        for pts in metas:
            c = (rtp - pts) % 2**32
            votes[c] = votes.get(c, 0) + 1
    return max(votes.items(), key=lambda kv: kv[1])[0]


def test_webrtc_plays_the_loops_frames_with_their_metadata(rtc_server: LiveServer) -> None:
    jpegs: dict[int, bytes] = {}

    @rtc_server.loop.bus.on("video")
    def keep(message: bytes) -> None:
        meta, jpeg = decode_video_message(message)
        jpegs[int(meta["seq"])] = jpeg
        if len(jpegs) > 600:
            del jpegs[min(jpegs)]

    try:
        got = asyncio.run(_watch(rtc_server.base_url, VIEWER, 4.0))
    finally:
        rtc_server.loop.bus.remove_callback("video", keep)
    frames, metas = got["frames"], got["metas"]
    assert len(frames) >= 40, f"{len(frames)} frames in 4 s"
    origin = _origin(frames, metas)
    matched = [(metas[(rtp - origin) % 2**32], image) for rtp, image in frames if (rtp - origin) % 2**32 in metas]
    assert len(matched) >= 0.95 * len(frames), f"{len(matched)} of {len(frames)} frames found their metadata"
    seqs = [m["seq"] for m, _ in matched]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    # The decoded picture is the frame its metadata names (the loop's JPEG of that seq), not a neighbour.
    psnrs, wrong = [], []
    for meta, image in matched[-20:]:
        seq = int(meta["seq"])
        if seq not in jpegs or seq - 5 not in jpegs:
            continue
        source = cv2.imdecode(np.frombuffer(jpegs[seq], np.uint8), cv2.IMREAD_COLOR)
        other = cv2.imdecode(np.frombuffer(jpegs[seq - 5], np.uint8), cv2.IMREAD_COLOR)
        assert source is not None and other is not None
        assert meta["width"] == image.shape[1] == source.shape[1] and meta["height"] == image.shape[0]
        psnrs.append(cv2.PSNR(image, source))
        wrong.append(cv2.PSNR(image, other))
    assert len(psnrs) >= 10
    assert float(np.median(psnrs)) >= 30.0, psnrs
    assert float(np.median(psnrs)) > float(np.median(wrong)) + 1.0, (psnrs, wrong)
    assert got["peer"]["encoder"] and got["peer"]["frames"] >= len(frames)


def test_the_bitrate_cap_is_applied_to_that_viewers_encoder(rtc_server: LiveServer) -> None:
    low = asyncio.run(_watch(rtc_server.base_url, OPERATOR, 4.0, bitrate_bps=150_000))
    high = asyncio.run(_watch(rtc_server.base_url, OPERATOR, 4.0, bitrate_bps=3_000_000))
    assert low["peer"]["max_bitrate_bps"] == 150_000 and high["peer"]["max_bitrate_bps"] == 3_000_000
    low_bps = 8 * low["peer"]["bytes"] / low["peer"]["age_s"]
    high_bps = 8 * high["peer"]["bytes"] / high["peer"]["age_s"]
    assert low_bps < 1.5 * 150_000 + 100_000, low["peer"]  # the first IDR comes before the cap applies
    assert high_bps > 2 * low_bps, (low["peer"], high["peer"])
    print("receiver estimates:", low["peer"]["estimate_bps"], high["peer"]["estimate_bps"])
    # aiortc's receiver estimates the link from abs-send-time and sends REMB: the encoder hears it
    assert high["peer"]["estimate_bps"] is not None and high["peer"]["estimate_bps"] > 0, high["peer"]
    assert high["peer"]["target_bitrate_bps"] <= high["peer"]["max_bitrate_bps"]


def test_signalling_needs_a_session_and_keeps_peers_apart(rtc_server: LiveServer) -> None:
    async def run() -> None:
        pc = aiortc.RTCPeerConnection()
        sdp = await _offer(pc)
        base = rtc_server.base_url
        async with httpx.AsyncClient(base_url=base, timeout=10) as anon:
            r = await anon.post("/api/webrtc/offer", json={"type": "offer", "sdp": sdp})
            assert r.status_code == 401
            # A session cookie without the page's Origin: the CSRF check refuses it before the route.
            login = await anon.post("/api/login", json={"token": VIEWER}, headers={"Origin": base})
            assert login.status_code == 200
            r = await anon.post("/api/webrtc/offer", json={"type": "offer", "sdp": sdp})
            assert r.status_code == 403
            r = await anon.post("/api/webrtc/offer", json={"type": "offer", "sdp": sdp}, headers={"Origin": base})
            assert r.status_code == 200, r.text  # the viewer role may watch
            peer_id = r.json()["peer_id"]
            peers = rtc_server.app.state.rtc_peers
            assert peer_id in peers.peers
            await anon.post("/api/logout", headers={"Origin": base})  # ends the session's peers too
            assert peer_id not in peers.peers
            r = await anon.post("/api/webrtc/offer", json={"type": "offer", "sdp": sdp}, headers={"Origin": base})
            assert r.status_code == 401
            r = await anon.post("/api/login", json={"token": VIEWER}, headers={"Origin": base})
            r = await anon.post("/api/webrtc/offer", json={"type": "offer", "sdp": sdp}, headers={"Origin": base})
            peer_id = r.json()["peer_id"]
        async with httpx.AsyncClient(base_url=base, headers={"Authorization": f"Bearer {OPERATOR}"},
                                     timeout=10) as other:
            assert (await other.get(f"/api/webrtc/{peer_id}")).status_code == 404  # not this session's
            r = await other.put(f"/api/webrtc/{peer_id}/bitrate", json={"max_bitrate_bps": 500_000})
            assert r.status_code == 404 and "peer_id" in r.json()["detail"]
            r = await other.post("/api/webrtc/offer", json={"type": "offer", "sdp": "v=0\r\nnot sdp at all"})
            assert r.status_code == 422 and "sdp" in r.text
            r = await other.post("/api/webrtc/offer", json={"type": "answer", "sdp": sdp})
            assert r.status_code == 422 and "type" in r.text
            r = await other.put("/api/webrtc/x/bitrate", json={"max_bitrate_bps": 10})
            assert r.status_code == 422 and "max_bitrate_bps" in r.text
            cfg = (await other.get("/api/webrtc")).json()
            assert cfg["enabled"] and cfg["bitrate_bps"] in cfg["bitrate_choices_bps"]
        await pc.close()

    asyncio.run(run())


def test_no_webrtc_when_it_is_off() -> None:
    for server in _serve(sim_speed=1.0, **{"api.webrtc.enabled": False}):
        with server.client(VIEWER) as client:
            assert client.get("/api/webrtc").json()["enabled"] is False
            r = client.post("/api/webrtc/offer", json={"type": "offer", "sdp": "v=0\r\n" + "x" * 20})
            assert r.status_code == 503 and "api.webrtc.enabled" in r.json()["detail"]
