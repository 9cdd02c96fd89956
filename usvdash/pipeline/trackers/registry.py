"""The tracker registry: name -> spec (module, factory, model files), imported only when used.

Listing trackers (``available()``, ``describe()``) imports no tracker family and loads no model;
``make_tracker()`` imports the one family it needs. Plug-ins from the ``usvdash.trackers``
entry-point group join the table (built-in names win).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from usvdash.errors import ConfigError, UnknownNameError
from usvdash.pipeline.trackers import models
from usvdash.pipeline.trackers.base import Tracker


@dataclass(frozen=True)
class TrackerSpec:
    """How to build one tracker: ``module:factory(**params)``, and the model files it needs."""

    name: str
    module: str
    factory: str
    description: str
    model_files: tuple[str, ...] = ()
    origin: str = "built-in"
    load: Callable[[], Callable[..., Tracker]] | None = None
    """Loader of the factory (plug-ins: the entry point's ``load``); None: import ``module``."""

    def factory_callable(self) -> Callable[..., Tracker]:
        if self.load is not None:
            return self.load()
        return getattr(importlib.import_module(self.module), self.factory)  # type: ignore[no-any-return]


_FAMILY = "usvdash.pipeline.trackers."
BUILTIN: dict[str, TrackerSpec] = {
    s.name: s
    for s in (
        TrackerSpec("mil", _FAMILY + "opencv_classic", "make_mil",
                    "OpenCV MIL: online boosting on Haar features; slow, drifts on water (no score)"),
        TrackerSpec("kcf", _FAMILY + "opencv_classic", "make_kcf",
                    "OpenCV KCF: kernelised correlation filter; fast, fixed scale, loses targets early"),
        TrackerSpec("csrt", _FAMILY + "opencv_classic", "make_csrt",
                    "OpenCV CSRT: discriminative correlation filter with channel/spatial reliability"),
        TrackerSpec("nanotrack", _FAMILY + "nanotrack", "make_nanotrack",
                    "NanoTrack v2 (cv2.TrackerNano): light Siamese tracker, the default",
                    ("nanotrack_v2_backbone.onnx", "nanotrack_v2_head.onnx")),
        TrackerSpec("vittrack", _FAMILY + "vittrack", "make_vittrack",
                    "VitTrack (cv2.TrackerVit): vision transformer; its score drops on loss",
                    ("vittrack.onnx",)),
        TrackerSpec("nanotrack3", _FAMILY + "nanotrack3", "make_nanotrack3",
                    "NanoTrack v3: Siamese tracker with usvdash's own pre/post-processing and "
                    "widened-search re-acquisition",
                    ("nanotrack_v3_backbone.onnx", "nanotrack_v3_head.onnx")),
        TrackerSpec("oracle", _FAMILY + "oracle", "make_oracle",
                    "Ground truth from the simulator (controller trials); ignores the pixels"),
    )
}


def specs() -> dict[str, TrackerSpec]:
    """Built-in specs plus discovered plug-ins (built-in names win)."""
    from usvdash.pipeline.trackers.plugins import discover

    table = dict(BUILTIN)
    for name, spec in discover().items():
        table.setdefault(name, spec)
    return table


def get_spec(name: str) -> TrackerSpec:
    table = specs()
    if name not in table:
        raise UnknownNameError("tracker", name, table)
    return table[name]


def make_tracker(name: str, **params: Any) -> Tracker:
    """Build the tracker registered as ``name``.

    Args:
        name: a registry name (``available()`` lists them).
        **params: fields of the family's frozen params dataclass (e.g. ``CsrtParams``).
    Returns:
        An uninitialised Tracker: call ``init(frame, box)`` first.
    Raises:
        UnknownNameError listing the names; ConfigError naming unknown params (or a plug-in
        that cannot be imported);
        ModelFileMissing / ModelFileCorrupt saying how to fetch the model files.
    """
    spec = get_spec(name)
    for file_name in spec.model_files:
        models.model_path(file_name)  # raises with the fix before any import of the family
    try:
        factory = spec.factory_callable()
    except ImportError as exc:
        if spec.origin == "built-in":
            raise
        raise ConfigError(f"tracker '{name}' ({spec.origin}) cannot be loaded: {exc}") from exc
    return factory(**params)


def available() -> dict[str, str | None]:
    """``{name: None}`` for trackers ready to build, ``{name: reason}`` for the others."""
    out: dict[str, str | None] = {}
    for name, spec in specs().items():
        if spec.origin != "built-in":
            from usvdash.pipeline.trackers.plugins import plugin_reason

            out[name] = plugin_reason(spec)
        else:
            out[name] = models.missing_reason(spec.model_files)
    return out


def describe() -> list[dict[str, Any]]:
    """One entry per tracker for the dashboard's select: name, description, needs_models, ready, reason."""
    ready = available()
    return [
        {
            "name": s.name,
            "description": s.description,
            "needs_models": list(s.model_files),
            "ready": ready[s.name] is None,
            "reason": ready[s.name],
            "origin": s.origin,
        }
        for s in specs().values()
    ]
