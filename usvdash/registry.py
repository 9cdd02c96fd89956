"""The shape every plug point shares: a name -> ``PluginSpec`` table, imported only when made.

Actuators and frame sources build through ``build``; it imports the family's module on demand
and checks the keyword parameters against the factory's signature, so a misspelt parameter is an
error naming it (and the valid ones) instead of a TypeError from deep inside a constructor.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from usvdash.errors import ConfigError, UnknownNameError


@dataclass(frozen=True)
class PluginSpec:
    """Where a family lives: ``module:factory``, and a one-line description for the UI."""

    module: str
    factory: str
    description: str


def build(kind: str, name: str, table: Mapping[str, PluginSpec], params: dict[str, Any]) -> Any:
    """``factory(**params)`` for the family registered as ``name`` in ``table``.

    Raises:
        UnknownNameError: ``name`` is not in ``table`` (the message lists the choices).
        ConfigError: a parameter is unknown, or a required one is missing.
    """
    spec = table.get(name)
    if spec is None:
        raise UnknownNameError(kind, name, table)
    factory = getattr(importlib.import_module(spec.module), spec.factory)
    signature = inspect.signature(factory)
    accepted = [p.name for p in signature.parameters.values() if p.kind is not p.VAR_KEYWORD]
    unknown = sorted(set(params) - set(accepted))
    if unknown:
        raise ConfigError(
            f"{kind} '{name}' has no parameter {', '.join(map(repr, unknown))};"
            f" choose from: {', '.join(accepted)}"
        )
    try:
        signature.bind(**params)
    except TypeError as exc:  # a missing required keyword
        raise ConfigError(f"{kind} '{name}': {exc}") from exc
    return factory(**params)
