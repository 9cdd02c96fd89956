"""``--world sitl`` without an autopilot: the scene's frame, the world placed on SITL's pose, and
bad options refused before anything starts (the closed loop itself: tests/integration)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, cast

import pytest

from usvdash.cli import main
from usvdash.config import load_settings
from usvdash.errors import ConfigError
from usvdash.pipeline.nav.mavlink import MavlinkNav
from usvdash.sim.world import World
from usvdash.sitl.backend import WayOnActuator, WorldFrameNav
from usvdash.sitl.launch import check_sitl_dir
from usvdash.types import NavState, Thrust


class FakeNav:
    """An autopilot's navigation at a fixed SITL ENU pose."""

    def __init__(self, x_m: float | None, y_m: float | None, psi_rad: float) -> None:
        self.state = NavState(t_s=0.0, psi_rad=psi_rad, r_rad_s=0.1, u_m_s=1.5, x_m=x_m, y_m=y_m,
                              ages_s=(("attitude", 0.0), ("position", 0.0)))

    def read(self, now_s: float) -> NavState:
        return self.state

    def close(self) -> None: ...


def world_nav(x_m: float | None, y_m: float | None, psi_rad: float) -> WorldFrameNav:
    return WorldFrameNav(cast(MavlinkNav, FakeNav(x_m, y_m, psi_rad)))


def test_the_start_pose_becomes_the_origin_heading_east() -> None:
    nav = world_nav(10.0, 20.0, math.pi / 2)  # SITL's boat 10 m E, 20 m N, heading north
    nav.rebase(10.0, 20.0, math.pi / 2)
    got = nav.pose(0.0)
    assert (got.x_m, got.y_m, got.psi_rad) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    # 3 m further north (ahead of it) is 3 m along the scene's +x; 2 m east is to its right (-y)
    nav.raw.state = FakeNav(12.0, 23.0, math.pi / 2 + 0.3).state  # type: ignore[attr-defined]
    got = nav.pose(0.0)
    assert (got.x_m, got.y_m, got.psi_rad) == pytest.approx((3.0, -2.0, 0.3), abs=1e-12)
    assert (got.u_m_s, got.r_rad_s) == (1.5, 0.1)  # body-frame speeds do not turn


def test_no_position_stays_none_and_heading_wraps() -> None:
    nav = world_nav(None, None, -3.0)
    nav.rebase(0.0, 0.0, 3.0)
    got = nav.pose(0.0)
    assert got.x_m is None and got.y_m is None
    assert got.psi_rad == pytest.approx(-6.0 + 2 * math.pi)


def test_the_lidar_comes_from_the_scene_the_pose_from_the_autopilot() -> None:
    s = load_settings(None)
    world = World(s.sim, seed=0, vehicle=s.simulated_vehicle)
    nav = world_nav(5.0, 0.0, 0.0)
    nav.attach(world, cast(Any, _NoLock()))
    got = nav.read(0.0)
    target = world.target
    assert got.x_m == 5.0
    assert got.range_m == pytest.approx(math.hypot(target.x_m, target.y_m), abs=0.5)  # the world's USV
    assert got.scan is not None and dict(got.ages_s)["range"] == 0.0


def test_place_usv_moves_the_camera_and_truth_not_the_target() -> None:
    s = load_settings(None)
    world = World(s.sim, seed=0, vehicle=s.simulated_vehicle)
    before = world.target
    box0, _ = world.ground_truth_box()
    world.place_usv(0.0, 0.0, 0.4)  # turned 23 deg left: the target moves right in the image
    box1, _ = world.ground_truth_box()
    assert box0 is not None and box1 is not None and box1.center[0] > box0.center[0] + 50
    assert world.usv.psi_rad == pytest.approx(0.4) and world.target == before
    with pytest.raises(Exception, match="finite"):
        world.place_usv(math.nan, 0.0, 0.0)


def test_bad_sitl_options_are_refused_naming_them(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["trial", "--world", "sitl", "--sitl-speedup", "0", "--out", str(tmp_path)]) != 0
    assert "--sitl-speedup must be > 0" in capsys.readouterr().err
    with pytest.raises(Exception, match="missing ardurover, params, rover.sh"):
        check_sitl_dir(tmp_path)


def test_a_turn_gets_the_way_on_it_needs_a_straight_stop_does_not() -> None:
    act = WayOnActuator("udpout:127.0.0.1:9", mode="guided", manage_modes=False, way_on_m_s=0.3,
                        turn_per_speed_rad_m=0.8, vehicle=load_settings(None).vehicle)
    try:
        pivot = act.targets_for(Thrust(-10.0, 10.0))  # a fast turn on the spot: 0 m/s asked
        assert pivot[1] > 0.3 * 0.8 and pivot[0] == 0.3  # capped at way_on_m_s
        slow = act.targets_for(Thrust(-2.0, 2.0))  # a slow turn on the spot
        assert 0.05 < slow[1] < 0.24 and slow[0] == pytest.approx(slow[1] / 0.8)  # just what it needs
        asked = super(WayOnActuator, act).targets_for
        for thrust in (Thrust(-4.0, 2.0), Thrust(-15.0, -5.0)):  # backing off while turning: way on
            u, r = asked(thrust)
            assert u < 0 and abs(r) > 0.05
            assert act.targets_for(thrust) == pytest.approx((min(0.3, abs(r) / 0.8), r))
        right = act.targets_for(Thrust(2.0, -2.0))  # the same either way round
        assert right[1] == pytest.approx(-slow[1]) and right[0] == pytest.approx(slow[0])
        assert act.targets_for(Thrust(-5.0, -5.0))[0] < 0  # backing straight off: as asked
        assert act.targets_for(Thrust(0.0, 0.0)) == (0.0, 0.0)  # stop is stop
        fast = act.targets_for(Thrust(20.0, 30.0))
        assert fast[0] > 0.3 and fast == super(WayOnActuator, act).targets_for(Thrust(20.0, 30.0))
    finally:
        act.close()
    with pytest.raises(ConfigError, match="turn_per_speed_rad_m must be > 0, got 0"):
        WayOnActuator("udpout:127.0.0.1:9", mode="guided", manage_modes=False, turn_per_speed_rad_m=0.0)


class _NoLock:
    def __enter__(self) -> None: ...

    def __exit__(self, *exc: object) -> None: ...


def test_on_a_hull_that_turns_astern_a_turn_while_backing_goes_out_astern() -> None:
    act = WayOnActuator("udpout:127.0.0.1:9", mode="guided", manage_modes=False, way_on_m_s=0.3,
                        turn_per_speed_rad_m=0.8, astern_turns=True, vehicle=load_settings(None).vehicle)
    try:
        asked = super(WayOnActuator, act).targets_for
        for thrust in (Thrust(-4.0, 2.0), Thrust(-15.0, -5.0)):  # backing off while turning
            u, r = asked(thrust)
            assert u < 0 and abs(r) > 0.05
            assert act.targets_for(thrust) == pytest.approx((min(u, -min(0.3, abs(r) / 0.8)), r))
        pivot = act.targets_for(Thrust(-10.0, 10.0))  # a turn on the spot still goes ahead
        assert pivot[0] == 0.3 and pivot[1] > 0.24
        assert act.targets_for(Thrust(0.0, 0.0)) == (0.0, 0.0)
    finally:
        act.close()


def test_every_sitl_hull_ships_its_parameters_and_maps_its_outputs() -> None:
    from usvdash.sitl.launch import DEFAULT_HULL, HULLS

    assert DEFAULT_HULL in HULLS
    for name, hull in HULLS.items():
        assert hull.model == name and hull.params.is_file(), name
        lines = dict(line.split()[:2] for line in hull.params.read_text().splitlines()
                     if line.strip() and not line.startswith("#"))
        assert lines["SIM_WIND_SPD"] == "0" and "ATC_STR_RAT_FF" in lines, name
    rudder = dict(line.split()[:2] for line in HULLS["motorboat"].params.read_text().splitlines()
                  if line.strip() and not line.startswith("#"))
    assert (rudder["SERVO1_FUNCTION"], rudder["SERVO3_FUNCTION"]) == ("26", "70")  # steering, throttle
    assert HULLS["motorboat"].astern_turns and not HULLS["motorboat-skid"].astern_turns


@pytest.mark.parametrize(("function", "astern_turns", "refused"), [
    (26.0, True, False), (73.0, False, False), (73.0, True, True), (26.0, False, True), (None, True, False)])
def test_the_hull_asked_must_be_the_hull_the_autopilot_drives(function: float | None, astern_turns: bool,
                                                              refused: bool) -> None:
    from types import SimpleNamespace

    from usvdash.sitl.backend import SitlBackend

    link = SimpleNamespace(read_param=lambda name, timeout_s: function if name == "SERVO1_FUNCTION" else None)
    backend = SimpleNamespace(speedup=1.0, world_nav=SimpleNamespace(raw=SimpleNamespace(link=link)))
    if refused:
        with pytest.raises(ConfigError, match=r"SERVO1_FUNCTION \d+\) but --sitl-model is"):
            SitlBackend._check_hull(cast(Any, backend), astern_turns)
    else:
        SitlBackend._check_hull(cast(Any, backend), astern_turns)
