"""The frame-source plug point: name -> PluginSpec (module, class), imported only when made.

The simulator's camera gets ``world``, ``fps`` and ``lock`` from the loop (injected), so the
settings give none of them.
"""

from __future__ import annotations

from typing import Any

from usvdash.pipeline.sources.base import FrameSource
from usvdash.registry import PluginSpec, Registry

SOURCES: Registry[FrameSource] = Registry("source")
"""Each source's constructor keywords are its parameters (``pipeline.source_params``)."""
SOURCES.register("sim", PluginSpec(
    "usvdash.pipeline.sources.sim", "SimSource", "the simulator's camera",
    injected=("world", "fps", "lock"),
))
SOURCES.register("video", PluginSpec(
    "usvdash.pipeline.sources.video", "VideoFileSource", "a video file, every frame",
))
SOURCES.register("images", PluginSpec(
    "usvdash.pipeline.sources.images", "ImageFolderSource", "a folder of images at a set fps",
))
SOURCES.register("recording", PluginSpec(
    "usvdash.recording.replay", "RecordingFrames", "an MCAP recording's frames, played on the wall clock",
))
SOURCES.register("camera", PluginSpec(
    "usvdash.pipeline.sources.camera", "CameraSource",
    "a live camera: device index, RTSP/HTTP URL, or a file played in real time",
))
SOURCES.register("mjpeg", PluginSpec(
    "usvdash.pipeline.sources.mjpeg", "MjpegSource", "an MJPEG stream over HTTP, newest frame only",
))


def source_names() -> list[str]:
    """The registered source names, sorted."""
    return sorted(SOURCES.names())


def make_source(name: str, **params: Any) -> FrameSource:
    """Open the frame source registered as ``name``.

    Args:
        name: one of ``source_names()``: "sim" (``world=``, ``fps=``), "video" (``path=``),
            "images" (``path=``, ``fps=``), "camera" (``device=`` 0 | "rtsp://..." | file).
        **params: the source's keyword arguments (all take ``hfov_deg=`` or ``intrinsics=``
            except "sim", whose frames carry the simulator's intrinsics).

    Raises:
        UnknownNameError: ``name`` is not registered (lists the choices).
        ConfigError: a parameter is unknown or invalid, or the source cannot be opened.
    """
    return SOURCES.make(name, **params)
