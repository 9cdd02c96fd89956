"""WebRTC signalling under /api/webrtc (docs/api.md): the page's offer in, the server's answer out.

Every route needs a logged-in caller (a viewer may watch) and, being POST/PUT/DELETE with a
session cookie, passes the CSRF check like the other routes; a peer is only ever seen and steered
by the session that made it (404 for anyone else's). Without aiortc, or with
``api.webrtc.enabled: false``, the offer gets 503 and the page uses the JPEG socket.
"""

from __future__ import annotations

import importlib.util
from typing import Any

from fastapi import APIRouter, HTTPException, Request

from usvdash.api.deps import Viewer
from usvdash.api.schemas import WebRtcBitrateRequest, WebRtcOfferRequest

router = APIRouter(prefix="/api/webrtc")
BITRATE_CHOICES_BPS = (250_000, 500_000, 800_000, 1_500_000, 3_000_000)


def unavailable(request: Request) -> str | None:
    """Why this server offers no WebRTC, or None when it does."""
    if not request.app.state.settings.api.webrtc.enabled:
        return "WebRTC is off on this server (api.webrtc.enabled)"
    if importlib.util.find_spec("aiortc") is None:
        return "WebRTC needs aiortc on the server: pip install 'usvdash[video]'"
    return None


def _peers(request: Request) -> Any:
    reason = unavailable(request)
    if reason is not None:
        raise HTTPException(503, reason)
    state = request.app.state
    if getattr(state, "rtc_peers", None) is None:
        from usvdash.api.video.rtc_peers import RtcPeers

        settings = state.settings.api
        state.rtc_peers = RtcPeers(settings.webrtc, settings.video, lambda: state.loop.bus)
    return state.rtc_peers


@router.get("")
def webrtc_config(request: Request, who: Viewer) -> dict[str, Any]:
    """What the page needs before its offer: whether WebRTC is on, the ICE servers, the bit rates."""
    s = request.app.state.settings.api.webrtc
    reason = unavailable(request)
    choices = sorted({b for b in (*BITRATE_CHOICES_BPS, s.bitrate_bps) if b <= s.max_bitrate_bps})
    return {"enabled": reason is None, "reason": reason,
            "ice_servers": [i.model_dump(exclude_none=True) for i in s.ice_servers],
            "bitrate_bps": s.bitrate_bps, "max_bitrate_bps": s.max_bitrate_bps, "bitrate_choices_bps": choices}


@router.post("/offer")
async def offer(body: WebRtcOfferRequest, request: Request, who: Viewer) -> dict[str, Any]:
    from usvdash.api.video.rtc_peers import NoPath, OfferRefused, TooManyPeers

    peers = _peers(request)
    try:
        peer, sdp = await peers.answer(who.client_id, body.sdp)
    except OfferRefused as exc:
        raise HTTPException(422, str(exc)) from None
    except TooManyPeers as exc:
        raise HTTPException(409, str(exc)) from None
    except NoPath as exc:
        raise HTTPException(503, str(exc)) from None
    return {"type": "answer", "sdp": sdp, **peer.describe()}


@router.get("/{peer_id}")
def peer_status(peer_id: str, request: Request, who: Viewer) -> dict[str, Any]:
    try:
        return _peers(request).get(who.client_id, peer_id).describe()
    except KeyError:
        raise HTTPException(404, f"peer_id: no WebRTC viewer '{peer_id[:40]}' of yours") from None


@router.put("/{peer_id}/bitrate")
def set_bitrate(peer_id: str, body: WebRtcBitrateRequest, request: Request, who: Viewer) -> dict[str, Any]:
    """Cap this viewer's encoder; the next frame is a keyframe at the new rate."""
    try:
        return _peers(request).set_bitrate(who.client_id, peer_id, body.max_bitrate_bps).describe()
    except KeyError:
        raise HTTPException(404, f"peer_id: no WebRTC viewer '{peer_id[:40]}' of yours") from None
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None


@router.delete("/{peer_id}")
async def close_peer(peer_id: str, request: Request, who: Viewer) -> dict[str, bool]:
    peers = _peers(request)
    try:
        peers.get(who.client_id, peer_id)
    except KeyError:
        raise HTTPException(404, f"peer_id: no WebRTC viewer '{peer_id[:40]}' of yours") from None
    await peers.close(peer_id)
    return {"ok": True}
