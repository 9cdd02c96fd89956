"""The navigation plug point: name -> PluginSpec (module, class), imported only when made.

The simulator's navigation gets ``world`` and ``lock`` from its backend (injected), so the
settings give neither.
"""

from __future__ import annotations

from typing import Any

from usvdash.pipeline.nav.base import NavSource
from usvdash.registry import PluginSpec, Registry

NAV_SOURCES: Registry[NavSource] = Registry("nav source")
"""Each source's constructor keywords are its parameters (``pipeline.nav_params``)."""
NAV_SOURCES.register("sim", PluginSpec(
    "usvdash.pipeline.nav.sim", "SimNav", "the simulator's IMU, DVL, GNSS and LiDAR",
    injected=("world", "lock"),
))
NAV_SOURCES.register("scripted", PluginSpec(
    "usvdash.pipeline.nav.scripted", "ScriptedNav", "a constant state or a table of samples",
))
NAV_SOURCES.register("recording", PluginSpec(
    "usvdash.recording.replay", "RecordingNav", "an MCAP recording's navigation, played back",
))
NAV_SOURCES.register("replay", PluginSpec(
    "usvdash.pipeline.nav.scripted", "ReplayNav", "a logged telemetry CSV played back",
))
NAV_SOURCES.register("mavlink", PluginSpec(
    "usvdash.pipeline.nav.mavlink", "MavlinkNav",
    "an ArduPilot autopilot over MAVLink (attitude, velocity, position, rangefinder)",
    needs=("pymavlink",),
))


def nav_names() -> list[str]:
    """The registered navigation source names, sorted."""
    return sorted(NAV_SOURCES.names())


def make_nav(name: str, **params: Any) -> NavSource:
    """Open the navigation source registered as ``name``.

    Raises:
        UnknownNameError: ``name`` is not registered (lists the choices).
        ConfigError: a parameter is unknown or invalid.
    """
    return NAV_SOURCES.make(name, **params)
