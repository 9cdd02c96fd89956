"""The embedded simulator world: dynamics, waves, wind, visibility, target boats, sensors, camera.

Public names: ``World``, ``apply_preset``, ``PRESETS``, ``SCENARIOS``, ``SEA_STATES``,
``VISIBILITIES``, ``expected_rule`` (see docs/simulator.md). They are imported lazily (PEP 562), so
importing a submodule (a command's options, for ``--help``) does not build the world's imports.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from usvdash.presets import PRESETS, apply_preset
    from usvdash.sim.scenes import expected_rule
    from usvdash.sim.target import SCENARIOS
    from usvdash.sim.visibility import VISIBILITIES
    from usvdash.sim.waves import SEA_STATES
    from usvdash.sim.world import World

_EXPORTS = {
    "PRESETS": "usvdash.presets",
    "apply_preset": "usvdash.presets",
    "expected_rule": "usvdash.sim.scenes",
    "SCENARIOS": "usvdash.sim.target",
    "VISIBILITIES": "usvdash.sim.visibility",
    "SEA_STATES": "usvdash.sim.waves",
    "World": "usvdash.sim.world",
}
__all__ = ["PRESETS", "SCENARIOS", "SEA_STATES", "VISIBILITIES", "World", "apply_preset", "expected_rule"]


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'usvdash.sim' has no attribute '{name}'")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
