"""External trackers through the ``usvdash.trackers`` entry-point group.

A package declares, in its pyproject.toml::

    [project.entry-points."usvdash.trackers"]
    dimp = "my_package.usvdash_plugin:make_dimp"

The factory is called with the user's params and returns an object with ``init(frame, box)`` and
``update(frame) -> TrackResult``. The description shown in the dashboard is the distribution's
summary (its metadata, so listing imports nothing); the module is imported when the tracker is built.
Discovery is the shared registry's (``usvdash.registry.entry_point_specs``).
"""

from __future__ import annotations

from usvdash.pipeline.trackers.registry import GROUP
from usvdash.registry import PluginSpec, entry_point_specs

__all__ = ["GROUP", "discover"]


def discover() -> dict[str, PluginSpec]:
    """Specs of every installed tracker plug-in, by entry-point name (first one wins on duplicates)."""
    return entry_point_specs(GROUP)
