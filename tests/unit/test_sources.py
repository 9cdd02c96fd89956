"""Frame sources on real frames: an MP4 written here, a sequence the simulator rendered, a video file
played as a live camera (newest-frame-only grabber), and the simulator's camera."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from usvdash.errors import ConfigError, UnknownNameError
from usvdash.pipeline.sources import FrameSource, make_source, source_names
from usvdash.pipeline.sources.camera import CameraSource
from usvdash.pipeline.sources.video import VideoFileSource
from usvdash.types import CameraFrame, CameraIntrinsics

from ..conftest import RENDERED_FRAMES

BITS = 8  # frame i shows i in binary as 8 black/white bars, so a decoded frame says its index


def pattern(i: int, size: tuple[int, int]) -> np.ndarray:
    width, height = size
    image = np.zeros((height, width, 3), np.uint8)
    bar = width // BITS
    for bit in range(BITS):
        if (i >> bit) & 1:
            image[:, bit * bar : (bit + 1) * bar] = 230
    return image


def write_clip(path: Path, frames: int, fps: float, size: tuple[int, int] = (160, 120)) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, size)
    assert writer.isOpened()
    for i in range(frames):
        writer.write(pattern(i, size))
    writer.release()
    return path


def index_of(frame: CameraFrame) -> int:
    bar = frame.image.shape[1] // BITS
    bits = [frame.image[:, b * bar + 2 : (b + 1) * bar - 2].mean() > 115 for b in range(BITS)]
    return sum(1 << b for b, on in enumerate(bits) if on)


def read_frame(source: FrameSource) -> CameraFrame:
    frame = source.read()
    assert frame is not None
    return frame


@pytest.fixture(scope="module")
def clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_clip(tmp_path_factory.mktemp("clip") / "clip.mp4", frames=40, fps=25.0)


def test_registry_lists_and_rejects_unknown() -> None:
    assert source_names() == ["camera", "images", "mjpeg", "recording", "sim", "video"]
    with pytest.raises(UnknownNameError, match="source 'webcam' unknown; choose one of: camera"):
        make_source("webcam")
    with pytest.raises(ConfigError, match="'video' has no parameter 'pth'; choose from: path"):
        make_source("video", pth="x.mp4")


def test_video_source_reads_every_frame_with_container_time(clip: Path) -> None:
    source = make_source("video", path=clip, hfov_deg=90.0)
    assert isinstance(source, FrameSource)
    assert isinstance(source, VideoFileSource)
    frames = list(source)
    source.close()
    assert len(frames) == 40
    assert [index_of(f) for f in frames] == list(range(40))
    assert [f.t_s for f in frames] == pytest.approx([i / 25.0 for i in range(40)])
    first = frames[0]
    assert first.image.shape == (120, 160, 3) and first.image.dtype == np.uint8
    assert first.intrinsics.fx_px == pytest.approx(80.0)  # (W/2) / tan(45 deg)
    assert source.read() is None and source.ended


def test_video_source_loop_and_bad_inputs(clip: Path, tmp_path: Path) -> None:
    source = make_source("video", path=clip, loop=True)
    frames = [read_frame(source) for _ in range(45)]
    source.close()
    assert index_of(frames[40]) == 0 and frames[44].t_s == pytest.approx(44 / 25.0)
    with pytest.raises(ConfigError, match="source 'video' needs parameter 'path'"):
        make_source("video")
    with pytest.raises(ConfigError, match="is not a file"):
        make_source("video", path=tmp_path / "missing.mp4")
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"not a video")
    with pytest.raises(ConfigError, match="cannot be opened"):
        make_source("video", path=junk)
    wrong = CameraIntrinsics.from_hfov(640, 480, 60.0)
    with pytest.raises(ConfigError, match="intrinsics are for 640x480 px but the frames are 160x1"):
        make_source("video", path=clip, intrinsics=wrong)


def test_images_source_on_a_rendered_sequence(rendered_sequences: Path) -> None:
    """A GOT-10k sequence folder: the frames in name order, the label files beside them ignored."""
    folder = rendered_sequences / "usvsim_0001_calm"
    assert (folder / "groundtruth.txt").is_file()
    source = make_source("images", path=folder, fps=10.0)
    frames = list(source)
    assert len(frames) == len(list(folder.glob("*.jpg"))) == RENDERED_FRAMES
    assert frames[5].t_s == pytest.approx(0.5)
    reference = cv2.imread(str(folder / "00000006.jpg"))
    assert reference is not None
    np.testing.assert_array_equal(frames[5].image, reference)
    assert not np.array_equal(frames[4].image, reference)
    assert frames[0].intrinsics.width_px == reference.shape[1] == 640
    with pytest.raises(ConfigError, match="fps must be > 0, got 0"):
        make_source("images", path=folder, fps=0)
    with pytest.raises(ConfigError, match="is not a folder"):
        make_source("images", path=folder / "00000001.jpg")


def test_images_source_rejects_empty_folder(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("no images here")
    with pytest.raises(ConfigError, match="has no images"):
        make_source("images", path=tmp_path)


def test_camera_grabber_keeps_only_the_newest_frame(tmp_path: Path) -> None:
    clip = write_clip(tmp_path / "live.mp4", frames=50, fps=100.0)  # 0.5 s played in real time
    source = make_source("camera", device=str(clip))
    assert isinstance(source, CameraSource)
    try:
        time.sleep(0.2)
        first = source.read()
        assert first is not None
        assert index_of(first) >= 5  # ~20 frames were grabbed meanwhile; the stale ones dropped
        # Nothing new since: None. (A frame arrives every 10 ms, so on a busy machine one may have
        # come in between the two reads; it must then be a newer one, never the same frame again.)
        again = source.read()
        assert again is None or index_of(again) > index_of(first)
        assert source.frames_dropped >= 4
        rest = ([again] if again is not None else []) + list(source)  # until the "camera" ends
    finally:
        source.close()
    indices = [index_of(first)] + [index_of(f) for f in rest]
    assert indices == sorted(indices) and len(set(indices)) == len(indices)
    assert indices[-1] == 49
    stamps = [first.t_s] + [f.t_s for f in rest]
    assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
    assert source.ended


def test_camera_slow_consumer_skips_frames(tmp_path: Path) -> None:
    clip = write_clip(tmp_path / "slow.mp4", frames=40, fps=100.0)
    source = make_source("camera", device=str(clip))
    assert isinstance(source, CameraSource)
    got = []
    try:
        for frame in source:
            got.append(index_of(frame))
            time.sleep(0.05)  # a 20 Hz tracker on a 100 Hz camera
    finally:
        source.close()
    assert 3 <= len(got) < 20  # far fewer than 40: it never queued a backlog
    assert got == sorted(got)
    assert source.frames_dropped + len(got) == source.frames_grabbed


def test_camera_bad_devices() -> None:
    with pytest.raises(ConfigError, match="not an index, a URL"):
        make_source("camera", device="no-such-camera.mp4")
    with pytest.raises(ConfigError, match="index must be >= 0"):
        make_source("camera", device=-1)
    with pytest.raises(ConfigError, match="cannot be opened"):
        make_source("camera", device=57)
    with pytest.raises(ConfigError, match="'rtsp://127.0.0.1:1/none' cannot be opened"):
        make_source("camera", device="rtsp://127.0.0.1:1/none")  # a real refused TCP connect


class _StandInWorld:
    """Used only when usvdash.sim.World is not importable yet (another engineer's module)."""

    def __init__(self) -> None:
        self.t_s = 0.0
        self.intrinsics = CameraIntrinsics.from_hfov(64, 48, 60.0)

    def step(self, dt_s: float) -> None:
        self.t_s += dt_s

    def render(self) -> CameraFrame:
        image = np.full((48, 64, 3), int(self.t_s * 100) % 256, np.uint8)
        return CameraFrame(image=image, t_s=self.t_s, intrinsics=self.intrinsics)


def _world_and_stepper() -> tuple[Any, Callable[[float], None]]:
    """The real simulator when it can render, else the stand-in."""
    try:
        from usvdash.config import Settings
        from usvdash.sim.world import World
        from usvdash.types import Thrust

        settings = Settings()
        settings.sim.camera.width_px, settings.sim.camera.height_px = 160, 120
        world = World(settings.sim)
        world.render()
    except ImportError:
        stand_in = _StandInWorld()
        return stand_in, stand_in.step
    return world, lambda dt_s: world.step(Thrust.zero(), dt_s)


def test_sim_source_renders_once_per_camera_period() -> None:
    world, step = _world_and_stepper()
    source = make_source("sim", world=world, fps=20.0)
    first = source.read()
    assert isinstance(first, CameraFrame) and first.t_s == pytest.approx(world.t_s)
    assert source.read() is None  # sim time has not moved: no new frame
    stamps = [first.t_s]
    for _ in range(30):  # 0.3 s of sim time in 10 ms steps
        step(0.01)
        frame = source.read()
        if frame is not None:
            stamps.append(frame.t_s)
    assert len(stamps) == 7  # t = 0, 0.05, ..., 0.30
    assert np.diff(stamps) == pytest.approx([0.05] * 6, abs=0.011)
    if hasattr(world, "reset"):
        world.reset()  # sim time goes back to 0: the camera starts again instead of stalling
    else:
        world.t_s = 0.0
    assert source.read() is not None
    source.close()
    assert source.read() is None
    with pytest.raises(ConfigError, match="needs world="):
        make_source("sim", world=object())


def test_sim_source_keeps_30_hz_when_sim_time_moves_in_20_ms_control_steps() -> None:
    world, step = _world_and_stepper()
    source = make_source("sim", world=world, fps=30.0)
    stamps = []
    for _ in range(150):  # 3 s of sim time at the live loop's 50 Hz control rate
        for _poll in range(3):  # the perception thread polls several times per control step
            frame = source.read()
            if frame is not None:
                stamps.append(frame.t_s)
        step(0.02)
    assert 89 <= len(stamps) <= 91  # 30 Hz on average, not 25 Hz (one frame per 40 ms)
    assert len(set(stamps)) == len(stamps)  # and never the same instant twice
    source.close()


class _FlakyCapture:
    """The hardware edge only: a V4L2 camera that delivers frames, drops out, and comes back."""

    opened = 0

    def __init__(self, device: int | str, *args: object) -> None:
        _FlakyCapture.opened += 1
        self.session = _FlakyCapture.opened
        self.frames_left = 5
        self.available = self.session != 2  # the first reopen attempt fails

    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's name
        return self.available

    def set(self, prop: int, value: float) -> bool:
        return True

    def get(self, prop: int) -> float:
        return 0.0

    def read(self) -> tuple[bool, np.ndarray | None]:
        time.sleep(0.005)
        if self.frames_left == 0:
            return False, None
        self.frames_left -= 1
        return True, pattern(10 * self.session + self.frames_left, (64, 48))

    def release(self) -> None:
        self.available = False


def test_camera_reconnects_after_the_stream_drops(monkeypatch: pytest.MonkeyPatch) -> None:
    import usvdash.pipeline.sources.camera as camera_module

    _FlakyCapture.opened = 0
    monkeypatch.setattr(camera_module.cv2, "VideoCapture", _FlakyCapture)
    source = make_source("camera", device=0, reconnect_s=0.05)
    assert isinstance(source, CameraSource)
    sessions: set[int] = set()
    try:
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline and 3 not in sessions:
            frame = source.wait(0.1)
            if frame is not None:
                sessions.add(index_of(frame) // 10)
        assert not source.ended  # a live camera does not end when its stream drops
    finally:
        source.close()
    assert sessions >= {1, 3}  # frames before the drop, and after the second reopen
    assert source.reconnects >= 1 and _FlakyCapture.opened >= 3
    assert source.ended
