"""The frame-source plug point: name -> (module, factory), imported only when made."""

from __future__ import annotations

from typing import Any

from usvdash.pipeline.sources.base import FrameSource
from usvdash.registry import PluginSpec, build

SOURCES: dict[str, PluginSpec] = {
    "sim": PluginSpec("usvdash.pipeline.sources.sim", "SimSource", "the simulator's camera"),
    "video": PluginSpec(
        "usvdash.pipeline.sources.video", "VideoFileSource", "a video file, every frame"
    ),
    "images": PluginSpec(
        "usvdash.pipeline.sources.images", "ImageFolderSource", "a folder of images at a set fps"
    ),
    "camera": PluginSpec(
        "usvdash.pipeline.sources.camera",
        "CameraSource",
        "a live camera: device index, RTSP/HTTP URL, or a file played in real time",
    ),
}


def source_names() -> list[str]:
    return sorted(SOURCES)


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
    return build("source", name, SOURCES, params)
