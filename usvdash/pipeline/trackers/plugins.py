"""External trackers through the ``usvdash.trackers`` entry-point group.

A package declares, in its pyproject.toml::

    [project.entry-points."usvdash.trackers"]
    dimp = "my_package.usvdash_plugin:make_dimp"

The factory is called with the user's params and returns an object with ``init(frame, box)`` and
``update(frame) -> TrackResult``. The description shown in the dashboard is the distribution's
summary (its metadata, so listing imports nothing); the module is imported when the tracker is built.
"""

from __future__ import annotations

import importlib.util
from importlib.metadata import EntryPoint, entry_points

from usvdash.pipeline.trackers.registry import TrackerSpec

GROUP = "usvdash.trackers"


def discover() -> dict[str, TrackerSpec]:
    """Specs of every installed plug-in, by entry-point name (first one wins on duplicates)."""
    found: dict[str, TrackerSpec] = {}
    for ep in entry_points(group=GROUP):
        if ep.name in found:
            continue
        dist = getattr(ep, "dist", None)
        origin = f"plug-in {dist.name if dist else '?'}"
        summary = (dist.metadata.get("Summary") if dist else None) or ep.value  # Summary is optional
        found[ep.name] = TrackerSpec(
            name=ep.name, module=ep.module, factory=ep.attr or "", origin=origin,
            description=f"{summary} ({origin})", load=_loader(ep),
        )
    return found


def _loader(ep: EntryPoint):  # type: ignore[no-untyped-def]
    return ep.load


def plugin_reason(spec: TrackerSpec) -> str | None:
    """None when the plug-in's module can be found, else why not (without importing it)."""
    top = spec.module.split(".")[0]
    try:
        found = importlib.util.find_spec(spec.module) is not None
    except ModuleNotFoundError:
        found = False
    if not found:
        return f"{spec.origin}: module {spec.module} not importable (is {top} installed?)"
    return None
