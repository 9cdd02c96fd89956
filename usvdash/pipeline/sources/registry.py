"""The frame-source plug point: name -> (module, factory), imported only when made."""

from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from typing import Any

from usvdash.errors import ConfigError, UnknownNameError
from usvdash.pipeline.sources.base import FrameSource


@dataclass(frozen=True)
class SourceSpec:
    module: str
    factory: str
    description: str


SOURCES: dict[str, SourceSpec] = {
    "sim": SourceSpec("usvdash.pipeline.sources.sim", "SimSource", "the simulator's camera"),
    "video": SourceSpec(
        "usvdash.pipeline.sources.video", "VideoFileSource", "a video file, every frame"
    ),
    "images": SourceSpec(
        "usvdash.pipeline.sources.images", "ImageFolderSource", "a folder of images at a set fps"
    ),
    "camera": SourceSpec(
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
    spec = SOURCES.get(name)
    if spec is None:
        raise UnknownNameError("source", name, SOURCES)
    factory = getattr(importlib.import_module(spec.module), spec.factory)
    signature = inspect.signature(factory)
    accepted = [p.name for p in signature.parameters.values() if p.kind is not p.VAR_KEYWORD]
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise ConfigError(
            f"source '{name}' has no parameter {', '.join(map(repr, unknown))};"
            f" choose from: {', '.join(accepted)}"
        )
    try:
        signature.bind(**params)
    except TypeError as exc:  # a missing required keyword
        raise ConfigError(f"source '{name}': {exc}") from exc
    return factory(**params)
