"""The family of boats: ranges, determinism, the option's parsing, trial specs per boat."""

from __future__ import annotations

import pytest

from usvdash.config import VehicleSettings
from usvdash.errors import ConfigError
from usvdash.trials.family import model_of, parse_vehicles, sample_boat, sample_family
from usvdash.trials.scenarios import build_specs, sim_settings_for


def test_boat_i_is_the_same_whatever_n() -> None:
    assert sample_family(3, 7)[2] == sample_family(10, 7)[2]
    assert sample_boat(2, 7) != sample_boat(2, 8)


def test_factors_stay_in_their_ranges() -> None:
    ref = VehicleSettings()
    boats = sample_family(60, 0)
    for b in boats:
        v = b.vehicle
        assert 0.5 <= v.mass_kg / ref.mass_kg <= 3.0
        assert 0.5 <= v.izz_kg_m2 / ref.izz_kg_m2 <= 4.0
        assert 0.5 <= v.yaw_drag_lin_n_m_s / ref.yaw_drag_lin_n_m_s <= 2.0
        assert 0.5 <= v.thrusters.max_n / ref.thrusters.max_n <= 2.0
        assert abs(v.thrusters.asymmetry) <= 0.1
        assert sum(c * c for c in b.current_m_s) <= 0.25 + 1e-12
        assert model_of(b).thrusters.asymmetry == 0.0
    assert any(b.unstable for b in boats) and not all(b.unstable for b in boats)


@pytest.mark.parametrize("text", ["family:0:1", "family:3", "boats:3:1", "family:x:1"])
def test_bad_vehicles_option_names_the_form(text: str) -> None:
    with pytest.raises(ConfigError, match="family:N:SEED"):
        parse_vehicles(text)


def test_trial_specs_run_each_condition_on_each_boat() -> None:
    from usvdash.config import Settings

    specs = build_specs(scenarios=["line"], seas=["calm"], controllers=["pid"], trackers=["oracle"],
                        seeds=1, duration_s=10.0, vehicles="family:3:5")
    assert [sp.family for sp in specs] == [(0, 5), (1, 5), (2, 5)]
    assert len({sp.key for sp in specs}) == 3
    s = sim_settings_for(Settings(), specs[1])
    boat = sample_boat(1, 5)
    assert s.simulated_vehicle == boat.vehicle
    assert s.vehicle == model_of(boat)
    assert s.sim.sea.current_m_s == boat.current_m_s


def test_trials_on_dask_give_the_same_files_as_one_process(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import numpy as np

    from usvdash.config import Settings
    from usvdash.trials.runner import load_run, run_all

    specs = build_specs(scenarios=["line"], seas=["calm"], controllers=["pid", "smc"],
                        trackers=["oracle"], seeds=1, duration_s=3.0, vehicles="family:1:0")
    assert run_all(specs, Settings(), tmp_path / "one") == {}
    assert run_all(specs, Settings(), tmp_path / "dask", workers=2, scheduler="local") == {}
    for sp in specs:
        a, b = load_run(tmp_path / "one", sp), load_run(tmp_path / "dask", sp)
        assert a.keys() == b.keys()
        for key in a:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_robustness_runs_only_the_chosen_controllers() -> None:
    from usvdash.trials.robustness import run_boat, table

    row = run_boat(sample_boat(3, 0), controllers=("lqr",))
    assert "lqr" in row and "pid" not in row and "smc" not in row
    assert set(table([row])) == {"lqr"}


def test_robustness_refuses_an_unknown_controller_by_name(capsys: pytest.CaptureFixture[str]) -> None:
    from usvdash.trials.robustness import main

    with pytest.raises(SystemExit):
        main(["--boats", "1", "--controllers", "lqr,mpc"])
    assert "--controllers must name some of pid, smc, lqr" in capsys.readouterr().err
