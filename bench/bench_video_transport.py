#!/usr/bin/env python3
"""JPEG socket against WebRTC (H.264) in chromium, one run, one sim scene: latency, server CPU, a slow link, bytes.

Starts one real ``usvdash serve`` (embedded simulator, 640x480 at 30 fps, sea ``--sea``, WebRTC on)
and opens the page in Debian's chromium. A page uses WebRTC as it does by default, or the JPEG socket
because ``RTCPeerConnection`` is removed before its scripts run (the page's own fallback). Parts:

1. **latency**: what the page records per drawn frame on both transports (web/js/video.js),
   ``Date.now() - t_wall_s`` of the frame's metadata (the server's capture stamp, same clock), p50/p95
   over ``--duration-s`` with one viewer, and again with ``--viewers`` pages open.
2. **server CPU**: the server process's (and its children's) CPU seconds per wall second (psutil)
   with no viewer, 1 and ``--viewers`` viewers per transport; ``per_viewer_cores`` = (N - idle) / N.
3. **shaped link**: a network namespace joined by a veth pair shaped by ``tc tbf`` to 1 Mbit/s each
   way, plus ``tc netem`` ``--delay-ms`` one way each direction where the kernel has it; where it has
   not, two TUN devices shaped by ``tc tbf`` and a user-space delay line between them
   (tests/integration/netlink.py, ``DelayedLink``). chromium runs inside the namespace; the server listens on the
   veth's near end. Frames per second and frame age (the same latency figure) per transport, and for
   WebRTC once more with the page's bit rate select at ``--slow-bitrate-bps``. Needs
   root and iproute2: elsewhere the part is skipped and ``shaped.skipped`` says why.
4. **bytes at matched quality**: bench/bench_video.py's offline rows on ``--offline-s`` of the same
   scene (sea, size, rate): the JPEG ladder and the WebRTC path's H.264 at ``--bitrates``, each scored
   by SSIM against the rendered frames; the cheapest of each with SSIM >= ``--ssim`` at 30 fps. Also the
   bytes per second the page really received on each transport (part 1's viewer).

Goals (issue 30): WebRTC bytes <= 1/4 of JPEG's at matched quality; WebRTC latency p50 <= JPEG's + 20
ms; live video on the slow link (>= 5 frames/s shown, frame age p50 <= 1 s). Prints one JSON object.

    python3 bench/bench_video_transport.py --duration-s 30
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import psutil
from bench_latency import percentile  # bench/ scripts run from this folder
from bench_video import h264, jpeg_ladder, render
from serving import VIEWER_TOKEN, free_port, start_server

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.integration.netlink import DelayedLink, LinkUnavailable, ShapedLink  # noqa: E402

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--allow-loopback-in-peer-connection", "--disable-features=WebRtcHideLocalIpsWithMdns"]
TRANSPORTS = ("jpeg", "webrtc")


class ServerCpu:
    """CPU seconds (user + system) of the server process and its children, as psutil reads them."""

    def __init__(self, pid: int) -> None:
        self.proc = psutil.Process(pid)

    def seconds(self) -> float:
        total = 0.0
        for p in (self.proc, *self.proc.children(recursive=True)):
            try:
                t = p.cpu_times()
                total += t.user + t.system
            except psutil.NoSuchProcess:
                continue
        return total


class VideoBytes:
    """Bytes of ``/ws/video`` messages a page received (its WebSocket frames, seen by Playwright)."""

    def __init__(self) -> None:
        self.n = 0

    def watch(self, ws: Any) -> None:
        if "/ws/video" in ws.url:
            ws.on("framereceived", lambda payload: setattr(self, "n", self.n + len(payload)))


class PageNotShowing(RuntimeError):
    """A page did not show frames over its transport in time; the message gives the page's state."""


def open_page(browser: Any, base: str, transport: str, counter: VideoBytes | None = None, *,
              min_frames: int = 10, timeout_s: float = 90.0) -> Any:
    """A logged-in viewer page showing frames over ``transport``; PageNotShowing if not in ``timeout_s``."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    page = browser.new_page(viewport={"width": 1280, "height": 800})
    if transport == "jpeg":
        page.add_init_script("delete window.RTCPeerConnection;")
    if counter is not None:
        page.on("websocket", counter.watch)
    page.goto(base + "/")
    page.fill("#token-input", VIEWER_TOKEN)
    page.click("#login-btn")
    try:
        page.wait_for_function("([t, n]) => window.__usvdash && window.__usvdash.videoTransport === t"
                               " && window.__usvdash.framesShown >= n", arg=[transport, min_frames],
                               timeout=timeout_s * 1000)
    except PlaywrightTimeout:
        state = page.evaluate("() => ({transport: window.__usvdash.videoTransport || null, frames_shown:"
                              " window.__usvdash.framesShown, why: window.__usvdash.videoFallbackReason || null,"
                              " rtc: window.__usvdash.rtc || null})")
        page.close()
        raise PageNotShowing(f"no {min_frames} frames over {transport} in {timeout_s:.0f} s; page: {state}") from None
    return page


def measure(page: Any, duration_s: float, cpu: ServerCpu, counter: VideoBytes | None) -> dict[str, Any]:
    """``page``'s frames over ``duration_s``: rate, age (latency) percentiles, bytes; the server's CPU and
    camera rate (a server starved of CPU by the machine shows it here: its camera falls below 30 Hz)."""
    page.evaluate("() => { window.__usvdash.latencies_ms = []; }")
    shown0 = page.evaluate("() => window.__usvdash.framesShown")
    b0 = counter.n if counter else 0
    c0, t0 = cpu.seconds(), time.monotonic()
    kbps: list[float] = []
    levels: dict[str, int] = {}
    camera_hz: list[float] = []
    targets: list[int] = []
    origin = "/".join(page.url.split("/")[:3])
    status_url = origin + "/api/status"  # with the page's session cookie
    peer_id = page.evaluate("() => window.__usvdash.videoTransport === 'webrtc' ? window.__usvdash.rtcPeerId : null")
    sent0 = page.request.get(f"{origin}/api/webrtc/{peer_id}").json()["bytes"] if peer_id else 0
    while time.monotonic() - t0 < duration_s:
        page.wait_for_timeout(min(1000.0, 1000 * (duration_s - (time.monotonic() - t0))) + 1)
        s = page.evaluate("() => ({kbps: window.__usvdash.rtc ? window.__usvdash.rtc.bitrate_kbps : null,"
                          " level: window.__usvdash.lastMeta ? window.__usvdash.lastMeta.level : null})")
        camera_hz.append(float(page.request.get(status_url).json()["camera_hz"]))
        if peer_id:  # the server's side of this viewer: the encoder's target under the cap (REMB)
            targets.append(int(page.request.get(f"{origin}/api/webrtc/{peer_id}").json()["target_bitrate_bps"]))
        if s["kbps"] is not None:
            kbps.append(float(s["kbps"]))
        if s["level"] is not None:
            levels[str(s["level"])] = levels.get(str(s["level"]), 0) + 1
    wall_s = time.monotonic() - t0
    cores = (cpu.seconds() - c0) / wall_s
    lat = page.evaluate("() => window.__usvdash.latencies_ms.slice()")
    rtc = page.evaluate("() => window.__usvdash.videoTransport === 'webrtc' ? window.__usvdash.rtc : null")
    shown = page.evaluate("() => window.__usvdash.framesShown") - shown0
    out: dict[str, Any] = {"wall_s": round(wall_s, 1), "frames_shown": shown, "fps_shown": round(shown / wall_s, 2),
                           "server_cpu_cores": round(cores, 3),
                           "server_camera_hz_median": round(statistics.median(camera_hz), 1)}
    if lat:
        out["latency_ms"] = {"p50": round(percentile(lat, 0.5), 1), "p95": round(percentile(lat, 0.95), 1),
                             "n": len(lat)}
    if counter is not None:
        out["received_bytes_per_s"] = round((counter.n - b0) / wall_s)
    if kbps:  # the page's own getStats() figure (inbound-rtp bytes), sampled once a second
        out["received_bytes_per_s"] = round(statistics.fmean(kbps) * 1000 / 8)
    if levels:
        out["jpeg_levels_sampled"] = levels
    if peer_id:
        peer = page.request.get(f"{origin}/api/webrtc/{peer_id}").json()
        out["server_encoder"] = {k: peer.get(k) for k in ("max_bitrate_bps", "estimate_bps", "pictures_lost",
                                                          "keyframes")}
        out["server_encoder"]["encoded_bps"] = round(8 * (peer["bytes"] - sent0) / wall_s)
        if targets:
            out["server_encoder"]["target_bitrate_bps"] = {"min": min(targets), "median": statistics.median(targets),
                                                           "last": targets[-1]}
    if rtc:  # frames the <video> painted, and how many found their metadata (only those are drawn)
        out["rtc_painted"] = {k: rtc.get(k) for k in ("frames", "matched", "unmatched", "fps", "rtt_ms",
                                                      "jitter_buffer_ms", "max_bitrate_bps")}
    return out


def idle_cores(cpu: ServerCpu, duration_s: float) -> float:
    c0, t0 = cpu.seconds(), time.monotonic()
    time.sleep(duration_s)
    return round((cpu.seconds() - c0) / (time.monotonic() - t0), 3)


def loopback_part(browser: Any, base: str, cpu: ServerCpu, args: argparse.Namespace, idle: float) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for transport in TRANSPORTS:
        try:
            out[transport] = loopback_rows(browser, base, cpu, args, idle, transport)
        except PageNotShowing as exc:  # recorded, and the other parts still run
            out[transport] = {"error": str(exc)}
        time.sleep(args.settle_s)  # the closed peers' and sockets' teardown, before the next transport
    return out


def loopback_rows(browser: Any, base: str, cpu: ServerCpu, args: argparse.Namespace, idle: float,
                  transport: str) -> dict[str, Any]:
    """One transport on loopback: 1 viewer, then ``--viewers``; the measured page is the first."""
    counter = VideoBytes() if transport == "jpeg" else None
    first = open_page(browser, base, transport, counter)
    first.wait_for_timeout(args.settle_s * 1000)
    one = measure(first, args.duration_s, cpu, counter)
    others = [open_page(browser, base, transport) for _ in range(args.viewers - 1)]
    first.wait_for_timeout(args.settle_s * 1000)
    many = measure(first, args.duration_s, cpu, counter)
    for page in (first, *others):
        page.close()
    return {"one_viewer": one, f"{args.viewers}_viewers": many,
            "per_viewer_cores": {"1": round(one["server_cpu_cores"] - idle, 3),
                                 str(args.viewers): round((many["server_cpu_cores"] - idle) / args.viewers, 3)}}


def shaped_part(pw: Any, base: str, cpu: ServerCpu, link: ShapedLink | DelayedLink, args: argparse.Namespace,
                work: Path) -> dict[str, Any]:
    """chromium inside the namespace (``ip netns exec`` around the binary; Playwright talks over a pipe)."""
    wrapper = work / "chromium-in-netns"
    wrapper.write_text(f"#!/bin/sh\nexec ip netns exec {link.namespace} {CHROMIUM} \"$@\"\n")
    wrapper.chmod(0o755)
    browser = pw.chromium.launch(executable_path=str(wrapper), args=CHROMIUM_ARGS)
    out: dict[str, Any] = {"rate": "1mbit", "delay_ms_each_way": args.delay_ms if link.netem else 0,
                           "delay": ("a user-space delay line (two TUN devices; this kernel has no tc netem)"
                                     if isinstance(link, DelayedLink) else "tc netem") if link.netem else
                           "none: no tc netem and no /dev/net/tun, so the link is 1 Mbit/s without the added delay"}
    try:
        # The two transports as a new viewer gets them, then WebRTC with the operator's bit rate select
        # set to --slow-bitrate-bps (the cap a viewer on such a link would pick).
        for name, transport in (("jpeg", "jpeg"), ("webrtc", "webrtc"),
                                (f"webrtc_at_{args.slow_bitrate_bps}_bps", "webrtc")):
            counter = VideoBytes() if transport == "jpeg" else None
            try:
                # The capped viewer starts at api.webrtc.bitrate_bps too: connected is enough to pick.
                page = open_page(browser, base, transport, counter, min_frames=3 if name == transport else 0,
                                 timeout_s=60)
            except PageNotShowing as exc:
                out[name] = {"error": str(exc), "live": False}
                time.sleep(args.settle_s)
                continue
            if name != transport:
                page.select_option("#video-bitrate", str(args.slow_bitrate_bps))
                page.wait_for_function("(b) => window.__usvdash.rtc.max_bitrate_bps === b",
                                       arg=args.slow_bitrate_bps, timeout=30_000)
            page.wait_for_timeout(args.settle_s * 1000)
            row = measure(page, args.duration_s, cpu, counter)
            row["live"] = row["fps_shown"] >= 5 and "latency_ms" in row and row["latency_ms"]["p50"] <= 1000
            out[name] = row
            page.close()
            time.sleep(args.settle_s)
    finally:
        browser.close()
    return out


def bytes_part(args: argparse.Namespace, jpeg_quality: int, gop_frames: int) -> dict[str, Any]:
    frames = render(args.offline_s, args.sea)
    ladder = jpeg_ladder(frames, jpeg_quality)
    rtc = [h264(frames, int(b), gop_frames, via_jpeg_quality=jpeg_quality) for b in args.bitrates.split(",")]
    jpeg_t = min((r for r in ladder if r["fps"] >= 30 and r["ssim"] >= args.ssim), key=lambda r: r["bytes_per_s"],
                 default=None)
    rtc_t = min((r for r in rtc if r["ssim"] >= args.ssim), key=lambda r: r["bytes_per_s"], default=None)
    return {"frames": len(frames), "ssim_min": args.ssim, "jpeg_ladder": ladder, "webrtc": rtc,
            "matched": {"jpeg": jpeg_t, "webrtc": rtc_t,
                        "bytes_ratio": round(rtc_t["bytes_per_s"] / jpeg_t["bytes_per_s"], 3)
                        if jpeg_t and rtc_t else None}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=30.0, help="measuring time of each phase")
    ap.add_argument("--settle-s", type=float, default=3.0, help="wait after each change before measuring")
    ap.add_argument("--viewers", type=int, default=4, help="viewers of the second phase, the measured page included")
    ap.add_argument("--sea", default="moderate", help="sea preset of the scene (server and offline frames)")
    ap.add_argument("--delay-ms", type=int, default=100, help="the slow link's delay each way (tc netem)")
    ap.add_argument("--no-shaped", action="store_true", help="skip the slow-link part")
    ap.add_argument("--only-shaped", action="store_true", help="only the slow-link part (no loopback, no bytes)")
    ap.add_argument("--slow-bitrate-bps", type=int, default=250_000,
                    help="the bit rate a WebRTC viewer picks on the slow link (one of the page's choices)")
    ap.add_argument("--offline-s", type=float, default=10.0, help="seconds of scene for the bytes part (RAM: 28 MB/s)")
    ap.add_argument("--bitrates", default="250000,500000,800000,1000000,2000000",
                    help="the WebRTC path's H.264 bit/s tried offline, comma-separated")
    ap.add_argument("--ssim", type=float, default=0.95, help="the matched quality: mean SSIM at least this")
    ap.add_argument("--server-log", default=None, metavar="FILE", help="keep the server's log there")
    args = ap.parse_args()
    if args.viewers < 1 or not args.duration_s > 0 or not args.offline_s > 0 or args.settle_s < 0:
        ap.error("--viewers must be >= 1, --duration-s and --offline-s > 0, --settle-s >= 0")
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # `timeout` still removes the namespace

    from playwright.sync_api import sync_playwright

    from usvdash.config import load_settings

    settings = load_settings()
    result: dict[str, Any] = {"bench": "video_transport", "cpus": os.cpu_count(),
                              "load_avg_1min_before": round(os.getloadavg()[0], 2), "duration_s": args.duration_s,
                              "viewers": args.viewers, "sea": args.sea, "video": "640x480 at 30 fps"}
    link: ShapedLink | DelayedLink | None = None
    skipped = "--no-shaped" if args.no_shaped else None
    if not args.no_shaped:
        try:
            link = ShapedLink.create(rate="1mbit", delay_ms=args.delay_ms)
            if not link.netem and args.delay_ms > 0:  # no sch_netem here: the delay in user space
                link.remove()
                try:
                    link = DelayedLink.create(rate="1mbit", delay_ms=args.delay_ms)
                except LinkUnavailable:
                    link = ShapedLink.create(rate="1mbit", delay_ms=args.delay_ms)
        except LinkUnavailable as exc:
            skipped = str(exc)
    proc = None
    work = Path(tempfile.mkdtemp(prefix="usvdash-bench-transport-"))
    try:
        host = link.host_ip if link else "127.0.0.1"  # the near end: loopback viewers reach it locally
        port = free_port()
        proc = start_server(port, work / "serve.log", host=host, args=["--no-viser", "--sea", args.sea], env={
            "USVDASH_SIM__CAMERA__WIDTH_PX": "640", "USVDASH_SIM__CAMERA__HEIGHT_PX": "480",
            "USVDASH_SIM__CAMERA__FPS": "30", "USVDASH_API__WEBRTC__ENABLED": "true",
            "USVDASH_API__WEBRTC__HOST_ADDRESSES": json.dumps([host]),
            "USVDASH_API__WEBRTC__MAX_PEERS": str(max(8, args.viewers + 2))})
        base = f"http://{host}:{port}"
        cpu = ServerCpu(proc.pid)
        with sync_playwright() as pw:
            time.sleep(args.settle_s)
            idle = idle_cores(cpu, args.duration_s)
            result["server_cpu_idle_cores"] = idle
            if not args.only_shaped:
                browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                try:
                    result["loopback"] = loopback_part(browser, base, cpu, args, idle)
                finally:
                    browser.close()
            result["shaped"] = {"skipped": skipped} if link is None else shaped_part(pw, base, cpu, link, args, work)
    finally:
        if proc is not None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
        if link is not None:
            link.remove()
        if args.server_log and (work / "serve.log").is_file():
            shutil.copyfile(work / "serve.log", args.server_log)
        shutil.rmtree(work, ignore_errors=True)
    if args.only_shaped:
        print(json.dumps(result, indent=1))
        return 0
    result["bytes"] = bytes_part(args, settings.api.jpeg_quality, settings.api.video.gop_frames)
    lb, matched, shaped = result["loopback"], result["bytes"]["matched"], result["shaped"]
    p50 = {t: lb[t].get("one_viewer", {}).get("latency_ms", {}).get("p50") for t in TRANSPORTS}
    result["goals"] = {"bytes_ratio_max": 0.25, "latency_p50_extra_ms_max": 20, "live_fps_min": 5,
                       "live_age_p50_ms_max": 1000}
    result["meets"] = {
        "bytes_quarter": matched["bytes_ratio"] is not None and matched["bytes_ratio"] <= 0.25,
        "latency_p50": None not in p50.values() and p50["webrtc"] <= p50["jpeg"] + 20,
        "live_on_slow_link": None if "skipped" in shaped else bool(shaped["webrtc"]["live"]),
        "live_on_slow_link_capped": None if "skipped" in shaped
        else bool(shaped[f"webrtc_at_{args.slow_bitrate_bps}_bps"]["live"]),
        "jpeg_live_on_slow_link": None if "skipped" in shaped else bool(shaped["jpeg"]["live"]),
    }
    result["load_avg_1min_after"] = round(os.getloadavg()[0], 2)
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
