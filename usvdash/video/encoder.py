"""H.264 encoding of the tracker's frames with FFmpeg (through PyAV), tuned for low latency.

Low latency means: no B-frames (a frame is sent as soon as it is encoded, never held back for
a later one), a short GOP (a receiver that joins or loses a packet recovers at the next IDR,
``gop_frames`` later), x264's ``zerolatency`` tune (no look-ahead, sliced threads) and a VBV
buffer of half a second, so a keyframe does not burst far above the bit rate. SPS/PPS precede
every IDR in band, which is what a late joiner such as QGroundControl needs over RTP.

``codec="auto"`` tries the hardware encoders FFmpeg knows (NVENC, Quick Sync, VA-API, V4L2 M2M)
and falls back to libx264; a hardware encoder that cannot open (no device) is skipped.
"""

from __future__ import annotations

import logging
from fractions import Fraction
from typing import Any

import cv2
import numpy as np

from usvdash.errors import ConfigError

log = logging.getLogger(__name__)

# Per encoder, the options that give each its low-latency behaviour (FFmpeg option names).
_LOW_LATENCY: dict[str, dict[str, str]] = {
    "h264_nvenc": {"preset": "p1", "tune": "ull", "zerolatency": "1", "delay": "0"},
    "h264_qsv": {"preset": "veryfast", "low_power": "1", "async_depth": "1"},
    "h264_vaapi": {},
    "h264_v4l2m2m": {},
    "libx264": {"preset": "veryfast", "tune": "zerolatency"},
    "libopenh264": {},
}
# Per encoder, its name for H.264's Constrained Baseline profile (what WebRTC peers negotiate: 42e01f).
_BASELINE: dict[str, str] = {"h264_nvenc": "baseline", "h264_qsv": "baseline", "h264_vaapi": "constrained_baseline",
                             "libx264": "baseline"}
AUTO_ORDER = ("h264_nvenc", "h264_qsv", "h264_vaapi", "h264_v4l2m2m", "libx264", "libopenh264")
TIME_BASE = Fraction(1, 90000)  # the RTP clock, so a packet's pts is its RTP timestamp


def _import_av() -> Any:
    try:
        import av
    except ImportError:
        raise ConfigError("H.264 video needs PyAV: pip install 'usvdash[video]'") from None
    return av


class H264Encoder:
    """Frames in, H.264 access units (Annex B byte stream) out; opened on the first frame.

    Args:
        bitrate_bps: the average bit rate (also the VBV max rate).
        gop_frames: an IDR every this many frames.
        framerate_hz: the nominal frame rate (rate control; the real times come as ``pts``).
        codec: "auto" or an FFmpeg encoder name (``AUTO_ORDER`` lists those tuned here).
        baseline: Constrained Baseline profile (no CABAC), which WebRTC browsers negotiate;
            otherwise the encoder's default profile (High for libx264), ~10 % fewer bytes.
    """

    def __init__(self, *, bitrate_bps: int, gop_frames: int, framerate_hz: float,
                 codec: str = "auto", baseline: bool = False) -> None:
        self._av = _import_av()
        if codec != "auto" and codec not in self._av.codecs_available:
            h264 = sorted(c for c in self._av.codecs_available if "264" in c)
            raise ConfigError(f"api.video.encoder '{codec}' is not in this FFmpeg; choose auto or one of: "
                              + ", ".join(h264))
        self._bitrate_bps = int(bitrate_bps)
        self.baseline = baseline
        self.gop_frames = int(gop_frames)
        self.framerate_hz = float(framerate_hz)
        self.codec = codec
        self.codec_name: str | None = None  # the encoder in use once open
        self._ctx: Any = None
        self._size: tuple[int, int] | None = None
        self._last_pts = -1
        self._target_bps: int | None = None  # below the cap: a congested viewer's (libx264 only)
        self._keyframe_wanted = False
        self.last_keyframe = False  # whether the last access unit was an IDR

    @property
    def bitrate_bps(self) -> int:
        return self._bitrate_bps

    @bitrate_bps.setter
    def bitrate_bps(self, value: int) -> None:
        """A new bit rate takes effect at the next frame, which is then an IDR (the encoder reopens)."""
        if int(value) != self._bitrate_bps:
            self._bitrate_bps = int(value)
            self._target_bps = None
            self._size = None

    @property
    def target_bps(self) -> int:
        """The average the encoder aims at now: ``bitrate_bps`` unless a congested link lowered it."""
        return self._target_bps or self._bitrate_bps

    def set_target_bps(self, value: int) -> bool:
        """Aim below the cap from the next frame, without an IDR (x264 reconfigures its rate control
        in place; the VBV maximum stays the cap's). False where the encoder cannot (not libx264, or
        not open yet): it keeps the cap."""
        if self._ctx is None or self.codec_name != "libx264":
            return False
        self._target_bps = min(int(value), self._bitrate_bps)  # encode() applies it, on its thread
        return True

    def request_keyframe(self) -> None:
        """The next frame is an IDR (a receiver lost a picture: PLI / FIR)."""
        self._keyframe_wanted = True

    def encode(self, image_bgr: np.ndarray, pts_90khz: int) -> bytes:
        """The access unit for one frame (b"" while the encoder still holds it, never with these settings)."""
        height, width = image_bgr.shape[:2]
        if self._size != (width, height):
            self._open(width, height)
        pad_w, pad_h = width % 2, height % 2  # 4:2:0 needs even sides: repeat the last row/column
        if pad_w or pad_h:
            image_bgr = cv2.copyMakeBorder(image_bgr, 0, pad_h, 0, pad_w, cv2.BORDER_REPLICATE)
        frame = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(image_bgr), format="bgr24")
        frame = frame.reformat(format="yuv420p")
        frame.pts = max(int(pts_90khz), self._last_pts + 1)
        frame.time_base = TIME_BASE
        if self._target_bps is not None and self._ctx.bit_rate != self._target_bps:
            self._ctx.bit_rate = self._target_bps
        if self._keyframe_wanted:
            frame.pict_type = self._av.video.frame.PictureType.I
            self._keyframe_wanted = False
        self._last_pts = frame.pts
        packets = self._ctx.encode(frame)
        self.last_keyframe = any(p.is_keyframe for p in packets)
        return b"".join(bytes(p) for p in packets)

    def close(self) -> None:
        self._ctx = None

    def _open(self, width: int, height: int) -> None:
        names = AUTO_ORDER if self.codec == "auto" else (self.codec,)
        errors = []
        for name in names:
            if name not in self._av.codecs_available:
                continue
            try:
                self._ctx = self._make(name, width + width % 2, height + height % 2)
            except Exception as exc:  # no device behind a hardware encoder: try the next
                errors.append(f"{name}: {exc}")
                continue
            self.codec_name, self._size = name, (width, height)
            self._target_bps = None
            log.info("H.264 encoder %s at %dx%d, %d bit/s", name, width, height, self.bitrate_bps)
            return
        raise ConfigError("api.video.encoder: no H.264 encoder opens (" + "; ".join(errors or ["none found"])
                          + "); install a PyAV wheel with libx264")

    def _make(self, name: str, width: int, height: int) -> Any:
        ctx = self._av.CodecContext.create(name, "w")
        ctx.width, ctx.height = width, height
        ctx.pix_fmt = "yuv420p"
        ctx.time_base = TIME_BASE
        ctx.framerate = Fraction(self.framerate_hz).limit_denominator(1001)
        ctx.bit_rate = self.bitrate_bps
        ctx.gop_size = self.gop_frames
        ctx.max_b_frames = 0
        ctx.options = {**_LOW_LATENCY.get(name, {}), "bf": "0", "g": str(self.gop_frames),
                       "maxrate": str(self.bitrate_bps), "bufsize": str(self.bitrate_bps // 2)}
        if self.baseline and name in _BASELINE:
            ctx.options = {**ctx.options, "profile": _BASELINE[name]}
        if name == "libx264":  # a fixed GOP: no scene-cut IDRs that would double a frame's size
            ctx.options = {**ctx.options, "x264-params": f"scenecut=0:min-keyint={self.gop_frames}:forced-idr=1"}
        ctx.open()
        return ctx
