"""Named environment presets: partial ``SimSettings`` merged over the user's settings.

The one vocabulary of ``--sea`` in every command (``serve``, ``sim``, ``dataset synth``, ``trial``,
``fake-autopilot``). Settings patches only (no simulator code), so the command line and the trials may
use them without importing the world. The scenario and visibility names are written out here too, for
the commands' ``--help`` (the settings, which own them, load pydantic);
tests/unit/test_cli_vocabulary.py checks them against the settings and the simulator.

``storm`` is the paper's test (waves gain 0.5, period 5 s, wind [1.5, -5.0, 0] m/s, dust storm);
its severity of 2 doubles the roll/pitch response, because such waves alone tilt a small boat
by only 1-2 degrees.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, overload

from usvdash.errors import ConfigError, check_choice

if TYPE_CHECKING:  # the settings (pydantic) load only when a preset is applied: --help stays light
    from usvdash.config import Settings, SimSettings

SCENARIO_GROUPS: dict[str, tuple[str, ...]] = {
    "": ("line", "triangle", "circle", "waypoints", "evasive"),
    "with obstacles": ("gap", "slalom", "pier"),
    "with other vessels": ("crossing-starboard", "crossing-port", "head-on", "overtaking", "overtaken"),
    "safety": ("keep-in",),
}
"""``sim.target.scenario``'s names (``usvdash.config.ScenarioName``) by family, for help texts."""

VISIBILITY_NAMES: tuple[str, ...] = ("clear", "haze", "fog", "dust")
"""``sim.visibility.kind``'s names (``usvdash.sim.visibility.VISIBILITIES``), for help texts."""

_CLEAR_LENS = {"droplets": 0, "splash_rate_hz": 0.0}

PRESETS: dict[str, dict[str, Any]] = {
    "calm": {
        "sea": {"state": "calm", "gain": None, "period_s": None, "severity": 1.0},
        "wind": {"mean_m_s": (0.0, 0.0, 0.0), "gust_sigma_m_s": 0.0},
        "visibility": {"kind": "clear", "visibility_m": None},
        "camera": _CLEAR_LENS,
    },
    "moderate": {
        "sea": {"state": "moderate", "gain": None, "period_s": None, "severity": 1.0},
        "wind": {"mean_m_s": (1.0, -2.0, 0.0), "gust_sigma_m_s": 0.5},
        "visibility": {"kind": "clear", "visibility_m": None},
        "camera": _CLEAR_LENS,
    },
    "rough": {
        "sea": {"state": "rough", "gain": None, "period_s": None, "severity": 2.0},
        "wind": {"mean_m_s": (3.0, -4.0, 0.0), "gust_sigma_m_s": 1.5},
        "visibility": {"kind": "haze", "visibility_m": None},
        "camera": {"droplets": 5, "splash_rate_hz": 0.1},
    },
    "storm": {
        "sea": {"state": "moderate", "gain": 0.5, "period_s": 5.0, "severity": 2.0},
        "wind": {"mean_m_s": (1.5, -5.0, 0.0), "gust_sigma_m_s": 1.0},
        "visibility": {"kind": "dust", "visibility_m": 200.0},
        "camera": {"droplets": 8, "splash_rate_hz": 0.2},
    },
    "fog": {
        "sea": {"state": "moderate", "gain": None, "period_s": None, "severity": 1.0},
        "wind": {"mean_m_s": (0.5, 0.0, 0.0), "gust_sigma_m_s": 0.3},
        "visibility": {"kind": "fog", "visibility_m": 150.0},
        "camera": {"droplets": 3, "splash_rate_hz": 0.0},
    },
    "glare": {
        "sea": {"state": "moderate", "gain": None, "period_s": None, "severity": 1.0},
        "wind": {"mean_m_s": (1.0, 0.0, 0.0), "gust_sigma_m_s": 0.3},
        "visibility": {"kind": "clear", "visibility_m": None, "sun_azimuth_rad": 0.05,
                       "sun_elevation_deg": 8.0, "glint_gain": 2.2},
        "camera": _CLEAR_LENS,
    },
}


def merge_patch(base: dict[str, Any], patch: dict[str, Any]) -> dict[str, Any]:
    """Recursive dict merge: ``patch`` wins, nested sections merge key by key."""
    out = dict(base)
    for key, value in patch.items():
        out[key] = merge_patch(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


@overload
def apply_preset(settings: SimSettings, name: str) -> SimSettings: ...
@overload
def apply_preset(settings: Settings, name: str) -> Settings: ...
def apply_preset(settings: SimSettings | Settings, name: str) -> SimSettings | Settings:
    """A copy of ``settings`` with preset ``name`` merged in; UnknownNameError lists the presets.

    Given the whole ``Settings`` instead, returns a copy with its ``sim`` section replaced.
    """
    from pydantic import ValidationError

    from usvdash.config import Settings, SimSettings, format_validation_error

    check_choice("preset", name, PRESETS)
    if isinstance(settings, Settings):
        return settings.model_copy(update={"sim": apply_preset(settings.sim, name)})
    try:
        return SimSettings.model_validate(merge_patch(settings.model_dump(), PRESETS[name]))
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc)) from None


def sea_presets() -> list[str]:
    """The names ``--sea`` takes in every command."""
    return list(PRESETS)


def scenario_names(*, without: tuple[str, ...] = ()) -> list[str]:
    """Every scenario name, in family order, less ``without`` (a trial has no ``waypoints``)."""
    return [n for names in SCENARIO_GROUPS.values() for n in names if n not in without]


def scenario_help(*, without: tuple[str, ...] = ()) -> str:
    """"line, triangle, ...; with obstacles: gap, ...; with other vessels: ...", for ``--scenario``."""
    parts = []
    for family, names in SCENARIO_GROUPS.items():
        kept = [n for n in names if n not in without]
        if kept:
            parts.append((f"{family}: " if family else "") + ", ".join(kept))
    return "; ".join(parts)


def sea_help() -> str:
    """The ``--sea`` help text every command shares."""
    return f"sea preset (waves, wind, visibility, lens; the same in every command): {', '.join(PRESETS)}"


def with_sea_preset(settings: Settings, name: str) -> Settings:
    """``settings`` with preset ``name`` merged into its ``sim`` section; unknown names list the choices."""
    return settings.model_copy(update={"sim": apply_preset(settings.sim, name)})
