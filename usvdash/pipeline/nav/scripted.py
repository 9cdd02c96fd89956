"""Scripted and replayed navigation: a boat's state from a table instead of sensors.

For bench tests of the links (a real camera or real thrusters with no boat around them) and for
replaying what a boat logged. Samples are held (zero-order) from their time stamp on; their age
grows until the next one, so a table that ends looks like a sensor that went silent, and the
supervisor treats it as one (``stale_after_s``).
"""

from __future__ import annotations

import bisect
import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from usvdash.errors import ConfigError
from usvdash.types import NavField, NavState

_FIELDS = ("psi_rad", "r_rad_s", "roll_rad", "pitch_rad", "u_m_s", "sog_m_s", "x_m", "y_m",
           "range_m", "range_bearing_rad")
_GROUPS: dict[NavField, tuple[str, ...]] = {
    "attitude": ("psi_rad", "r_rad_s", "roll_rad", "pitch_rad"),
    "speed": ("u_m_s", "sog_m_s"),
    "position": ("x_m", "y_m"),
    "range": ("range_m", "range_bearing_rad"),
}


def _number(row: Mapping[str, Any], key: str, where: str) -> float | None:
    value = row.get(key)
    if value is None or value == "":
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: '{key}' must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ConfigError(f"{where}: '{key}' must be finite, got {value!r}")
    return number


class ScriptedNav:
    """A navigation state from ``rows`` (dicts with ``t_s`` and any NavState field), or constant.

    Args:
        rows: samples sorted by ``t_s`` (seconds on the loop's clock, from when the source opened
            unless ``absolute_time``); with none, one constant sample from the keyword values.
        psi_rad, u_m_s, r_rad_s, range_m, range_bearing_rad: the constant state without rows.
        stale_after_s: a sample older than this reports ``fault`` (the sensor went silent).
        absolute_time: rows are stamped in the loop clock's own seconds.
    """

    def __init__(
        self,
        *,
        rows: Sequence[Mapping[str, Any]] | None = None,
        psi_rad: float = 0.0,
        u_m_s: float = 0.0,
        r_rad_s: float = 0.0,
        range_m: float | None = None,
        range_bearing_rad: float | None = None,
        stale_after_s: float = 1.0,
        absolute_time: bool = False,
    ) -> None:
        if not (isinstance(stale_after_s, int | float) and stale_after_s > 0):
            raise ConfigError(f"nav scripted stale_after_s must be > 0, got {stale_after_s!r}")
        self.stale_after_s = float(stale_after_s)
        self._constant = not rows
        if not rows:
            rows = [{"t_s": 0.0, "psi_rad": psi_rad, "u_m_s": u_m_s, "r_rad_s": r_rad_s,
                     "range_m": range_m, "range_bearing_rad": range_bearing_rad}]
        self._samples = [self._parse(i, row) for i, row in enumerate(rows)]
        times = [t for t, _ in self._samples]
        if any(b < a for a, b in zip(times, times[1:], strict=False)):
            raise ConfigError("nav scripted rows must be sorted by t_s")
        self._times = times
        self._absolute = absolute_time
        self._t0_s: float | None = None

    @staticmethod
    def _parse(index: int, row: Mapping[str, Any]) -> tuple[float, dict[str, float | None]]:
        where = f"nav row {index}"
        t_s = _number(row, "t_s", where)
        if t_s is None:
            raise ConfigError(f"{where}: 't_s' is required")
        unknown = set(row) - set(_FIELDS) - {"t_s"}
        if unknown:
            raise ConfigError(
                f"{where}: unknown field(s) {', '.join(sorted(unknown))}; choose from: t_s, "
                + ", ".join(_FIELDS)
            )
        return t_s, {key: _number(row, key, where) for key in _FIELDS}

    def read(self, now_s: float) -> NavState:
        if self._t0_s is None:
            self._t0_s = 0.0 if self._absolute else now_s
        t_rel = now_s - self._t0_s
        i = max(0, bisect.bisect_right(self._times, t_rel) - 1)
        sample_t, values = self._samples[i]
        age_s = 0.0 if self._constant else max(0.0, t_rel - sample_t)
        ages = tuple(
            (group, age_s) for group, keys in _GROUPS.items()
            if any(values[k] is not None for k in keys)
        )
        fault = None
        if age_s > self.stale_after_s:
            fault = f"scripted navigation ended {age_s:.1f} s ago"
        return NavState(
            t_s=now_s,
            psi_rad=values["psi_rad"] or 0.0,
            r_rad_s=values["r_rad_s"] or 0.0,
            roll_rad=values["roll_rad"] or 0.0,
            pitch_rad=values["pitch_rad"] or 0.0,
            u_m_s=values["u_m_s"] or 0.0,
            sog_m_s=values["sog_m_s"],
            x_m=values["x_m"],
            y_m=values["y_m"],
            range_m=values["range_m"],
            range_bearing_rad=values["range_bearing_rad"],
            ages_s=ages,
            fault=fault,
        )

    def close(self) -> None:
        """Nothing to release."""


def read_nav_csv(path: str | Path) -> list[dict[str, Any]]:
    """Rows of a telemetry CSV (``usvdash sim``'s ``telemetry.csv`` or the same columns).

    ``lidar_range_m``/``lidar_bearing_rad`` become ``range_m``/``range_bearing_rad``.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"nav replay path '{p}' not found")
    with p.open(newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames is None or "t_s" not in reader.fieldnames:
            raise ConfigError(f"nav replay '{p}' needs a header with a 't_s' column")
        rows = []
        for raw in reader:
            row = {k: v for k, v in raw.items() if k in _FIELDS or k == "t_s"}  # a log has more
            row.setdefault("range_m", raw.get("lidar_range_m", ""))
            row.setdefault("range_bearing_rad", raw.get("lidar_bearing_rad", ""))
            rows.append(row)
    if not rows:
        raise ConfigError(f"nav replay '{p}' has no rows")
    return rows


class ReplayNav(ScriptedNav):
    """A logged run played back on the loop's clock, from its first row at the first ``read``.

    Args:
        path: a telemetry CSV with ``t_s`` and NavState columns (``usvdash sim`` writes one).
        stale_after_s: after the log ends, the navigation reports a fault this much later.
    """

    def __init__(self, *, path: str | Path, stale_after_s: float = 1.0) -> None:
        rows = read_nav_csv(path)
        t0 = float(rows[0]["t_s"])
        shifted = [{**r, "t_s": float(r["t_s"]) - t0} for r in rows]
        super().__init__(rows=shifted, stale_after_s=stale_after_s)
        self.path = Path(path)
