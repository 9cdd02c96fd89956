"""The embedded simulator world: dynamics, waves, wind, visibility, target boats, sensors, camera.

Public names: ``World``, ``apply_preset``, ``PRESETS``, ``SCENARIOS``, ``SEA_STATES``,
``VISIBILITIES``, ``expected_rule`` (see docs/simulator.md).
"""

from usvdash.presets import PRESETS, apply_preset
from usvdash.sim.scenes import expected_rule
from usvdash.sim.target import SCENARIOS
from usvdash.sim.visibility import VISIBILITIES
from usvdash.sim.waves import SEA_STATES
from usvdash.sim.world import World

__all__ = ["PRESETS", "SCENARIOS", "SEA_STATES", "VISIBILITIES", "World", "apply_preset", "expected_rule"]
