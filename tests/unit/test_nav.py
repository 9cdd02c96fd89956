"""Navigation sources: scripted and replayed states, their ages and faults, the registry."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from usvdash.errors import ConfigError, UnknownNameError
from usvdash.pipeline.nav import NavSource, make_nav, nav_names
from usvdash.pipeline.nav.scripted import ReplayNav, ScriptedNav
from usvdash.types import DvlReading, ImuReading, LidarReading, NavState


def test_registry_lists_and_refuses_with_the_choices() -> None:
    assert nav_names() == ["mavlink", "recording", "replay", "scripted", "sim"]
    with pytest.raises(UnknownNameError, match="choose one of: mavlink, recording, replay, scripted, sim"):
        make_nav("gps")
    with pytest.raises(ConfigError, match="has no parameter 'heading'"):
        make_nav("scripted", heading=1.0)


def test_a_constant_script_is_always_fresh_and_healthy() -> None:
    nav = make_nav("scripted", psi_rad=0.3, u_m_s=1.2, range_m=9.0, range_bearing_rad=0.1)
    assert isinstance(nav, NavSource)
    for now in (0.0, 5.0, 500.0):
        state = nav.read(now)
        assert (state.psi_rad, state.u_m_s, state.range_m) == (0.3, 1.2, 9.0)
        assert state.healthy and state.age_s("attitude") == 0.0 and state.t_s == now


def test_rows_are_held_from_their_time_and_go_stale_when_they_end() -> None:
    nav = ScriptedNav(rows=[{"t_s": 0.0, "psi_rad": 0.0, "u_m_s": 1.0},
                            {"t_s": 1.0, "psi_rad": 0.5, "u_m_s": 1.5}], stale_after_s=0.5)
    assert nav.read(100.0).psi_rad == 0.0  # the first read starts the script's clock
    s = nav.read(100.7)
    assert s.psi_rad == 0.0 and s.age_s("attitude") == pytest.approx(0.7)
    assert s.fault is not None  # 0.7 s since its sample: over stale_after_s
    s = nav.read(101.2)
    assert s.psi_rad == 0.5 and s.healthy and s.age_s("speed") == pytest.approx(0.2)
    s = nav.read(102.0)
    assert not s.healthy and "ended" in (s.fault or "")
    assert s.age_s("range") is None  # never given


def test_bad_rows_name_the_row_and_the_field() -> None:
    with pytest.raises(ConfigError, match="nav row 1: 'psi_rad' must be a number"):
        ScriptedNav(rows=[{"t_s": 0.0}, {"t_s": 1.0, "psi_rad": "north"}])
    with pytest.raises(ConfigError, match="unknown field"):
        ScriptedNav(rows=[{"t_s": 0.0, "yaw": 1.0}])
    with pytest.raises(ConfigError, match="sorted"):
        ScriptedNav(rows=[{"t_s": 1.0}, {"t_s": 0.0}])
    with pytest.raises(ConfigError, match="finite"):
        ScriptedNav(rows=[{"t_s": 0.0, "u_m_s": math.inf}])


def test_replay_reads_the_simulators_telemetry_csv(tmp_path: Path) -> None:
    path = tmp_path / "telemetry.csv"
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", "t_s", "x_m", "y_m", "psi_rad", "u_m_s", "r_rad_s", "lidar_range_m",
                    "lidar_bearing_rad", "visibility"])
        w.writerow([0, "10.0", "0", "0", "0.1", "1.0", "0.0", "12.5", "-0.05", "visible"])
        w.writerow([1, "10.5", "0.5", "0", "0.2", "1.1", "0.2", "", "", "visible"])
    nav = ReplayNav(path=path)
    first = nav.read(3.0)
    assert (first.psi_rad, first.range_m, first.range_bearing_rad, first.x_m) == (0.1, 12.5, -0.05, 0.0)
    later = nav.read(3.6)
    assert later.psi_rad == 0.2 and later.range_m is None and later.r_rad_s == 0.2
    with pytest.raises(ConfigError, match="not found"):
        ReplayNav(path=tmp_path / "missing.csv")


def test_navstate_from_sensor_readings_and_health() -> None:
    s = NavState.from_readings(ImuReading(0.01, 0.02, 1.0, 0.1, t_s=2.0), DvlReading(1.5),
                               LidarReading(8.0, 0.05))
    assert (s.psi_rad, s.r_rad_s, s.u_m_s, s.range_m, s.t_s) == (1.0, 0.1, 1.5, 8.0, 2.0)
    assert s.healthy and s.vehicle_state().psi_rad == 1.0
    assert not NavState(t_s=0.0, psi_rad=math.nan).healthy
