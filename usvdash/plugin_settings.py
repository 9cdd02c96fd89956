"""Plug-in names and their parameters in the settings, checked against the registries at load.

A typo in ``control.actuator`` or a tracker parameter fails in ``load_settings`` with the valid
choices, not inside the server later. ``Settings`` calls ``check_plugin_settings`` from a model
validator. The registries are found by address (``module:NAME``) and imported only then, so the
settings module depends on no plug-in package (control imports the settings; it must not reach
the pipeline through them), and a params dataclass's module is imported only when parameters
are given.

A new plug point adds one ``PluginSetting`` row here.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from usvdash.errors import ConfigError
from usvdash.registry import Registry


@dataclass(frozen=True)
class PluginSetting:
    """Where one plug point's choice sits in the settings, and which registry checks it."""

    registry: str
    """``module:NAME`` of the ``Registry`` instance."""
    name: str
    """Dotted field holding the chosen plug-in's name (``pipeline.tracker``)."""
    params: str | None = None
    """Dotted field of the chosen plug-in's parameters (``pipeline.tracker_params``)."""
    params_by_name: str | None = None
    """Dotted field of a mapping, plug-in name -> its parameters (``control.gains``); every key
    must name a plug-in, chosen or not, since switching at runtime uses them."""


PLUGIN_SETTINGS: tuple[PluginSetting, ...] = (
    PluginSetting("usvdash.pipeline.sources.registry:SOURCES", "pipeline.source", "pipeline.source_params"),
    PluginSetting("usvdash.pipeline.trackers.registry:TRACKERS", "pipeline.tracker", "pipeline.tracker_params"),
    PluginSetting("usvdash.control.registry:CONTROLLERS", "control.controller", params_by_name="control.gains"),
    PluginSetting("usvdash.control.actuators.registry:ACTUATORS", "control.actuator", "control.actuator_params"),
    PluginSetting("usvdash.pipeline.nav.registry:NAV_SOURCES", "pipeline.nav", "pipeline.nav_params"),
)


def check_plugin_settings(settings: Any, table: tuple[PluginSetting, ...] = PLUGIN_SETTINGS) -> None:
    """Raise ConfigError naming every bad plug-in name or parameter, each with its field.

    E.g. "pipeline.tracker: tracker 'csrt2' unknown; choose one of: csrt, kcf, ..." or
    "pipeline.tracker_params: tracker 'nanotrack' has no parameter 'engin'; choose from: engine, ...".
    """
    problems: list[str] = []
    for row in table:
        registry = registry_at(row.registry)
        name = _get(settings, row.name)
        try:
            registry.spec(name)
        except ConfigError as exc:
            problems.append(f"{row.name}: {exc}")
        else:
            if row.params is not None:
                _check(problems, row.params, registry, name, _get(settings, row.params))
        if row.params_by_name is not None:
            for other, params in _get(settings, row.params_by_name).items():
                try:
                    registry.spec(other)
                except ConfigError as exc:
                    problems.append(f"{row.params_by_name}: {exc}")
                    continue
                _check(problems, f"{row.params_by_name}.{other}", registry, other, params)
    if problems:
        raise ConfigError("; ".join(problems))


def registry_at(address: str) -> Registry[Any]:
    """The ``Registry`` at ``module:NAME`` (imports the module)."""
    module, _, attr = address.partition(":")
    registry = getattr(importlib.import_module(module), attr)
    if not isinstance(registry, Registry):
        raise TypeError(f"{address} is a {type(registry).__name__}, not a Registry")
    return registry


def _check(problems: list[str], field: str, registry: Registry[Any], name: str, params: Any) -> None:
    try:
        registry.validate(name, params)
    except ConfigError as exc:
        problems.append(f"{field}: {exc}")


def _get(settings: Any, dotted: str) -> Any:
    node = settings
    for part in dotted.split("."):
        node = getattr(node, part)
    return node
