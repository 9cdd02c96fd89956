"""Trial specifications: which scenario, sea, controller, tracker and seed one closed-loop run uses.

A spec is a frozen value with a stable file name, so the runner can write one result file per run
and skip the runs already on disk (resume), and the report reads only those files.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

from usvdash.config import (
    ENCOUNTER_SCENARIOS,
    OBSTACLE_SCENARIOS,
    SAFETY_SCENARIOS,
    Settings,
    expected_rule,
    with_scenario_keep_in,
)
from usvdash.errors import ConfigError, UnknownNameError
from usvdash.presets import apply_preset, sea_presets

SCENARIOS = ("line", "triangle", "circle", "evasive", *OBSTACLE_SCENARIOS, *ENCOUNTER_SCENARIOS,
             *SAFETY_SCENARIOS)
"""Target paths a trial may use (``usvdash.sim`` also has ``waypoints``, which needs points): the
plain paths, the obstacle family, the encounter family and the safety family (``usvdash.sim.scenes``)."""

__all__ = ["ENCOUNTER_SCENARIOS", "OBSTACLE_SCENARIOS", "SCENARIOS", "TrialSpec", "build_specs",
           "expected_rule", "sim_settings_for"]


@dataclass(frozen=True)
class TrialSpec:
    """One closed-loop run."""

    scenario: str
    sea: str
    controller: str
    tracker: str
    seed: int
    duration_s: float
    family: tuple[int, int] | None = None
    """``(index, family_seed)`` of a boat of ``--vehicles family:N:SEED``; None: the settings' boat."""

    @property
    def key(self) -> str:
        """File-name stem, unique per spec."""
        boat = "" if self.family is None else f"_f{self.family[1]}b{self.family[0]:03d}"
        return (f"{self.scenario}_{self.sea}_{self.controller}_{self.tracker}_s{self.seed}"
                f"_{self.duration_s:g}s{boat}")

    @property
    def group(self) -> tuple[str, str, str, str]:
        """What the mean +- std is taken over seeds (and the boats of a family) of."""
        return (self.scenario, self.sea, self.controller, self.tracker)


def sim_settings_for(settings: Settings, spec: TrialSpec) -> Settings:
    """``settings`` with the spec's sea preset and target scenario applied (seed set per run)."""
    sim = apply_preset(settings.sim, spec.sea)
    sim = sim.model_copy(update={
        "seed": spec.seed,
        "target": sim.target.model_copy(update={"scenario": spec.scenario}),
    })
    settings = with_scenario_keep_in(settings, sim.target)
    if spec.family is None:
        return settings.model_copy(update={"sim": sim})
    from usvdash.trials.family import model_of, sample_boat

    boat = sample_boat(*spec.family)
    sim = sim.model_copy(update={
        "vehicle": boat.vehicle,
        "sea": sim.sea.model_copy(update={"current_m_s": boat.current_m_s}),
    })
    return settings.model_copy(update={"sim": sim, "vehicle": model_of(boat)})


def build_specs(
    *,
    scenarios: Sequence[str],
    seas: Sequence[str],
    controllers: Sequence[str],
    trackers: Sequence[str],
    seeds: int,
    duration_s: float,
    vehicles: str | None = None,
) -> list[TrialSpec]:
    """The full grid, every name checked against its registry first (UnknownNameError lists them).

    ``vehicles``: ``"family:N:SEED"`` runs every condition on each of the N boats of that family
    (``usvdash.trials.family``; the controllers are given each boat's true model).
    """
    from usvdash.control import available_controllers
    from usvdash.pipeline.trackers import available

    if seeds < 1:
        raise ConfigError(f"--seeds must be >= 1, got {seeds}")
    if not duration_s > 0:
        raise ConfigError(f"--duration-s must be > 0, got {duration_s}")
    checks = (
        ("scenario", scenarios, list(SCENARIOS)),
        ("sea", seas, sea_presets()),
        ("controller", controllers, list(available_controllers())),
    )
    for kind, names, choices in checks:
        if not names:
            raise ConfigError(f"give at least one {kind}; choose from: {', '.join(choices)}")
        for name in names:
            if name not in choices:
                raise UnknownNameError(kind, name, choices)
    ready = available()
    for name in trackers:
        if name not in ready:
            raise UnknownNameError("tracker", name, ready)
        if ready[name] is not None:
            raise ConfigError(f"tracker '{name}' is not ready: {ready[name]}")
    boats: list[tuple[int, int] | None] = [None]
    if vehicles:
        from usvdash.trials.family import parse_vehicles

        n, family_seed = parse_vehicles(vehicles)
        boats = [(i, family_seed) for i in range(n)]
    return [
        TrialSpec(sc, sea, ctrl, trk, seed, float(duration_s), boat)
        for sc, sea, ctrl, trk, seed, boat in itertools.product(
            scenarios, seas, controllers, trackers, range(seeds), boats
        )
    ]
