"""The dashboard on real-device plug-ins only: a video file, scripted navigation, VESCs on CAN.

A real uvicorn on 127.0.0.1 serves a 320x240 video of a boat the simulator rendered; navigation is
scripted; thrust goes to python-can's virtual bus, where a second bus reads the frames back. No
simulator world may be built (the test counts constructions).
"""

from __future__ import annotations

import json
import math
import threading
import time
from pathlib import Path

import can
import cv2
import pytest
from websockets.sync.client import connect

from usvdash.bench.datasets import load_dataset
from usvdash.pipeline.guidance import pixel_bearing
from usvdash.types import CameraIntrinsics

from .conftest import OPERATOR, _serve

W, H = 320, 240


@pytest.fixture(scope="module")
def clip_320(rendered_sequences: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list]:
    """A rendered sequence (a boat on a moderate sea) at 320x240, and its ground truth in those pixels."""
    seq = load_dataset(rendered_sequences / "usvsim_0002_moderate", "got10k").sequences[0]
    images = seq.frames
    first = cv2.imread(str(images[0]))
    assert first is not None
    sx, sy = W / first.shape[1], H / first.shape[0]
    path = tmp_path_factory.mktemp("clip") / "boat_320.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), 30.0, (W, H))
    for image_path in images:
        image = cv2.imread(str(image_path))
        assert image is not None
        writer.write(cv2.resize(image, (W, H), interpolation=cv2.INTER_AREA))
    writer.release()
    return path, [(x * sx, y * sy, w * sx, h * sy) for x, y, w, h in seq.gt.tolist()]


def test_video_scripted_nav_and_can_with_no_simulator(
    clip_320: tuple[Path, list[tuple[float, float, float, float]]], no_world_built: list[int]
) -> None:
    path, boxes = clip_320
    channel = "usvdash-devices-test"
    rx = can.Bus(channel=channel, interface="virtual")
    overrides = {
        "pipeline.source": "video",
        "pipeline.source_params": {"path": str(path), "loop": True, "hfov_deg": 60.0},
        "pipeline.nav": "scripted",
        "pipeline.nav_params": {"psi_rad": 0.3, "u_m_s": 0.5},
        "pipeline.tracker": "csrt",
        "control.actuator": "can",
        "control.actuator_params": {"channel": channel, "interface": "virtual",
                                    "left_id": 1, "right_id": 2},
    }
    server_gen = _serve(1.0, **overrides)
    server = next(server_gen)
    try:
        with server.client(OPERATOR) as op:
            status = op.get("/api/status").json()
            assert status["simulated"] is False
            assert op.get("/api/sim/environment").status_code == 422  # no simulator here
            # the picked box is in the 320x240 frame's own pixels
            deadline = time.monotonic() + 20
            while server.loop.frame_size() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            assert server.loop.frame_size() == (W, H)
            assert op.post("/api/lease").status_code == 200
            x, y, w, h = boxes[0]
            r = op.post("/api/target", json={"x0": x / W, "y0": y / H,
                                             "x1": (x + w) / W, "y1": (y + h) / H})
            assert r.status_code == 200, r.text
            got = r.json()["box"]
            assert all(abs(a - b) < 1e-6 for a, b in zip(got, (x, y, w, h), strict=True)), got
            # the bearing of the tracked box is that of its pixel in a 320-wide 60-degree camera
            k = CameraIntrinsics.from_hfov(W, H, 60.0)
            deadline = time.monotonic() + 20
            latest = None
            while time.monotonic() < deadline:
                latest = server.loop.core.latest
                if latest is not None and latest.track and latest.verdict == "tracking" \
                        and latest.guidance.bearing_rad is not None:
                    break
                time.sleep(0.05)
            assert latest is not None and latest.track is not None and latest.track.box is not None
            cx, cy = latest.track.box.center
            expected = math.atan(-(cx - W / 2) / ((W / 2) / math.tan(math.radians(30.0))))
            assert latest.guidance.bearing_rad == pytest.approx(expected, abs=1e-6)
            assert latest.guidance.bearing_rad == pytest.approx(pixel_bearing(cx, cy, k), abs=1e-9)
            # heading setpoint = scripted heading + bearing
            assert latest.guidance.setpoint is not None
            assert latest.guidance.setpoint.psi_rad == pytest.approx(0.3 + expected, abs=1e-6)
            # arm with a live link: current reaches the CAN bus
            with connect(server.ws_url("/ws/control"),
                         additional_headers={"Authorization": f"Bearer {OPERATOR}"}) as ws:
                stop = threading.Event()

                def beat() -> None:
                    deadline = time.monotonic() + 30
                    while not stop.wait(0.05) and time.monotonic() < deadline:
                        ws.send(json.dumps({"type": "heartbeat"}))

                t = threading.Thread(target=beat, daemon=True)
                t.start()
                try:
                    deadline = time.monotonic() + 15
                    armed = None
                    while time.monotonic() < deadline:
                        armed = op.post("/api/arm")
                        if armed.status_code == 200:
                            break
                        time.sleep(0.1)
                    assert armed is not None
                    assert armed.status_code == 200, armed.text
                    currents: list[int] = []
                    deadline = time.monotonic() + 10
                    while time.monotonic() < deadline and not any(c != 0 for c in currents):
                        msg = rx.recv(timeout=0.5)
                        if msg is not None and msg.arbitration_id >> 8 == 1:
                            currents.append(int.from_bytes(msg.data[:4], "big", signed=True))
                    assert any(c != 0 for c in currents), "no current on the CAN bus while armed"
                finally:
                    stop.set()
                    t.join(timeout=2)
            op.post("/api/disarm")
    finally:
        server_gen.close()
        rx.shutdown()
