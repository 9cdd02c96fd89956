#!/usr/bin/env python3
"""Bytes per second of the JPEG ladder against H.264 at matched picture quality, one sim scene.

Renders ``--duration-s`` of the embedded simulator's camera (640x480 at 30 fps, the boat ahead,
the USV under way, sea ``--sea``) once, then encodes the same frames

- as the dashboard's JPEG ladder (``usvdash.api.video.flow.LEVELS``: level 0 is the loop's own
  JPEG at ``api.jpeg_quality``; lower levels are smaller, coarser and slower), each scored after
  decoding and scaling back to the full size;
- as the page's WebRTC video does (``webrtc``): the loop's JPEG decoded, then H.264 Constrained
  Baseline from a per-viewer ``H264Encoder`` at each ``--bitrates`` value, with the encoder's CPU
  time per second of video (one viewer's cost on the server, in cores);
- as H.264 through ``usvdash.video`` (the encoder and RTP packetizer QGroundControl's stream uses,
  default GOP) at each ``--bitrates`` value, RTP headers counted in the bytes; decoded by FFmpeg,
  converted to BGR by OpenCV as the GStreamer test's frames are.

Quality is SSIM (Wang et al. 2004, 11x11 Gaussian window, sigma 1.5, on the luma) and PSNR (BGR)
against the rendered frame, both averaged over the frames a viewer gets (a level at 10 fps is
scored on the frames it sends). ``matched_level0`` picks the cheapest H.264 bit rate whose mean SSIM and
PSNR reach JPEG level 0's (``matched_level0``, null when no bit rate tried does), and, with the
issue's threshold (``--ssim``, 0.95), the cheapest of each at 30 fps (``matched_ssim``: the ladder's
10-15 fps levels are cheaper still but show a third to half of the frames). Also the encoder's wall
time per frame on this machine (one encoder per camera, shared by all viewers). Prints one JSON.

    python3 bench/bench_video.py --duration-s 10
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from typing import Any

import cv2
import numpy as np

from usvdash.api.video.flow import LEVELS
from usvdash.config import load_settings
from usvdash.presets import with_sea_preset
from usvdash.sim.backend import SimBackend
from usvdash.types import Thrust
from usvdash.video.encoder import H264Encoder
from usvdash.video.rtp import RtpH264Packetizer

FPS = 30.0


def render(duration_s: float, sea: str) -> list[np.ndarray]:
    settings = with_sea_preset(load_settings(), sea)
    backend = SimBackend(settings)
    frames = []
    for _ in range(max(2, int(round(duration_s * FPS)))):
        backend.advance(Thrust(60.0, 55.0), 1.0 / FPS)
        frame = backend.frames.read()
        if frame is not None:
            frames.append(frame.image)
    backend.close()
    return frames


def ssim(a_bgr: np.ndarray, b_bgr: np.ndarray) -> float:
    """Mean SSIM of the luma (Wang et al. 2004: K1 0.01, K2 0.03, Gaussian 11x11, sigma 1.5)."""
    a = cv2.cvtColor(a_bgr, cv2.COLOR_BGR2GRAY).astype(np.float64)
    b = cv2.cvtColor(b_bgr, cv2.COLOR_BGR2GRAY).astype(np.float64)
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2
    blur = lambda x: cv2.GaussianBlur(x, (11, 11), 1.5)  # noqa: E731
    mu_a, mu_b = blur(a), blur(b)
    var_a, var_b = blur(a * a) - mu_a**2, blur(b * b) - mu_b**2
    cov = blur(a * b) - mu_a * mu_b
    num = (2 * mu_a * mu_b + c1) * (2 * cov + c2)
    den = (mu_a**2 + mu_b**2 + c1) * (var_a + var_b + c2)
    return float(np.mean(num / den))


def score(decoded: list[np.ndarray], sources: list[np.ndarray]) -> dict[str, float]:
    return {"ssim": round(statistics.fmean(ssim(d, s) for d, s in zip(decoded, sources, strict=True)), 4),
            "psnr_db": round(statistics.fmean(float(cv2.PSNR(d, s)) for d, s in zip(decoded, sources,
                                                                                     strict=True)), 2)}


def jpeg_ladder(frames: list[np.ndarray], quality0: int) -> list[dict[str, Any]]:
    h, w = frames[0].shape[:2]
    rows = []
    for k, level in enumerate(LEVELS):
        step = max(1, int(round(FPS / level.max_fps)))
        picked = frames[::step]
        sizes, decoded = [], []
        for image in picked:
            small = cv2.resize(image, (w // level.reduce, h // level.reduce), interpolation=cv2.INTER_AREA) \
                if level.reduce > 1 else image
            ok, jpeg = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, level.quality or quality0])
            assert ok
            sizes.append(len(jpeg))
            back = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)
            assert back is not None
            decoded.append(cv2.resize(back, (w, h), interpolation=cv2.INTER_LINEAR) if level.reduce > 1 else back)
        rows.append({"level": k, "size": f"{w // level.reduce}x{h // level.reduce}",
                     "quality": level.quality or quality0, "fps": level.max_fps,
                     "bytes_per_s": round(statistics.fmean(sizes) * level.max_fps),
                     **score(decoded, picked)})
    return rows


def h264(frames: list[np.ndarray], bitrate_bps: int, gop_frames: int, *,
         via_jpeg_quality: int | None = None) -> dict[str, Any]:
    """``via_jpeg_quality``: the WebRTC path, which encodes the loop's JPEG (decoded) in Constrained
    Baseline (usvdash.api.video.rtc_track); scored against the rendered frames all the same."""
    import av

    encoder = H264Encoder(bitrate_bps=bitrate_bps, gop_frames=gop_frames, framerate_hz=FPS,
                          baseline=via_jpeg_quality is not None)
    packetizer = RtpH264Packetizer()
    decoder = av.CodecContext.create("h264", "r")
    total, decoded, encode_s, cpu_s = 0, [], [], 0.0
    for k, image in enumerate(frames):
        if via_jpeg_quality is not None:
            ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, via_jpeg_quality])
            assert ok
        c0 = time.process_time()
        t0 = time.perf_counter()
        if via_jpeg_quality is not None:
            from_jpeg = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)  # SharedDecoder: once for all viewers
            assert from_jpeg is not None
            image = from_jpeg
        au = encoder.encode(image, int(k * 90000 / FPS))
        encode_s.append(time.perf_counter() - t0)
        cpu_s += time.process_time() - c0
        total += sum(len(p) for p in packetizer.packets(au, int(k * 90000 / FPS)))
        for frame in decoder.decode(av.Packet(au)):
            # I420 to BGR by OpenCV: swscale's own conversion loses ~2 dB on its way back
            decoded.append(cv2.cvtColor(frame.to_ndarray(format="yuv420p"), cv2.COLOR_YUV2BGR_I420))
    assert len(decoded) == len(frames), f"{len(decoded)} of {len(frames)} frames decoded"
    return {"bitrate_bps": bitrate_bps, "encoder": encoder.codec_name,
            "bytes_per_s": round(total / (len(frames) / FPS)),
            # CPU time of this encoder (and, via JPEG, the decode) per second of 30 fps video: the
            # server's cost of one more viewer on this path, in cores.
            "cpu_cores_per_viewer": round(cpu_s / (len(frames) / FPS), 3),
            "encode_ms_p50": round(1e3 * statistics.median(encode_s), 2), **score(decoded, frames)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=10.0, help="seconds of scene at 30 fps")
    parser.add_argument("--sea", default="moderate", help="sea preset of the scene")
    parser.add_argument("--bitrates", default="125000,250000,500000,1000000,2000000,4000000,8000000",
                        help="H.264 bit/s, comma-separated")
    parser.add_argument("--ssim", type=float, default=0.95, help="the matched quality: mean SSIM at least this")
    parser.add_argument("--gop-frames", type=int, default=load_settings().api.video.gop_frames)
    args = parser.parse_args()
    if not args.duration_s > 0:
        parser.error(f"--duration-s must be > 0, got {args.duration_s}")
    settings = load_settings()
    frames = render(args.duration_s, args.sea)
    ladder = jpeg_ladder(frames, settings.api.jpeg_quality)
    rows = [h264(frames, int(b), args.gop_frames) for b in args.bitrates.split(",")]
    rtc = [h264(frames, int(b), args.gop_frames, via_jpeg_quality=settings.api.jpeg_quality)
           for b in args.bitrates.split(",")]
    ref = ladder[0]
    full_rate = [r for r in ladder if r["fps"] >= FPS]  # like for like: the ladder's 30 fps levels
    jpeg_t = min((r for r in full_rate if r["ssim"] >= args.ssim), key=lambda r: r["bytes_per_s"], default=None)
    h264_t = min((r for r in rows if r["ssim"] >= args.ssim), key=lambda r: r["bytes_per_s"], default=None)
    h264_0 = next((r for r in rows if r["ssim"] >= ref["ssim"] and r["psnr_db"] >= ref["psnr_db"]), None)
    rtc_t = min((r for r in rtc if r["ssim"] >= args.ssim), key=lambda r: r["bytes_per_s"], default=None)
    print(json.dumps({
        "bench": "video", "frames": len(frames), "size": f"{frames[0].shape[1]}x{frames[0].shape[0]}",
        "fps": FPS, "sea": args.sea, "machine": platform.machine(), "jpeg_ladder": ladder, "h264": rows,
        "matched_ssim": {"ssim_min": args.ssim, "jpeg": jpeg_t, "h264": h264_t,
                         "bytes_ratio": round(h264_t["bytes_per_s"] / jpeg_t["bytes_per_s"], 3)
                         if jpeg_t and h264_t else None},
        "webrtc": rtc,
        "matched_ssim_webrtc": {"ssim_min": args.ssim, "jpeg": jpeg_t, "webrtc": rtc_t,
                                "bytes_ratio": round(rtc_t["bytes_per_s"] / jpeg_t["bytes_per_s"], 3)
                                if jpeg_t and rtc_t else None},
        "matched_level0": None if h264_0 is None else {
            "jpeg_bytes_per_s": ref["bytes_per_s"], "h264_bitrate_bps": h264_0["bitrate_bps"],
            "bytes_ratio": round(h264_0["bytes_per_s"] / ref["bytes_per_s"], 3)},
    }, indent=1))

if __name__ == "__main__":
    main()
