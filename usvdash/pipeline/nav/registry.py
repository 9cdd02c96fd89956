"""The navigation plug point: name -> (module, factory), imported only when made."""

from __future__ import annotations

from typing import Any

from usvdash.pipeline.nav.base import NavSource
from usvdash.registry import PluginSpec, build

NAV_SOURCES: dict[str, PluginSpec] = {
    "sim": PluginSpec("usvdash.sim.backend", "SimNav", "the simulator's IMU, DVL and LiDAR"),
    "scripted": PluginSpec(
        "usvdash.pipeline.nav.scripted", "ScriptedNav", "a constant state or a table of samples"
    ),
    "replay": PluginSpec(
        "usvdash.pipeline.nav.scripted", "ReplayNav", "a logged telemetry CSV played back"
    ),
}


def nav_names() -> list[str]:
    return sorted(NAV_SOURCES)


def make_nav(name: str, **params: Any) -> NavSource:
    """Open the navigation source registered as ``name``.

    Raises:
        UnknownNameError: ``name`` is not registered (lists the choices).
        ConfigError: a parameter is unknown or invalid.
    """
    return build("nav source", name, NAV_SOURCES, params)
