"""Settings: YAML file, USVDASH_* environment overrides, errors that name the field."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from usvdash.config import load_settings, with_override
from usvdash.errors import ConfigError


def test_defaults_are_the_reference_vehicle_and_loopback() -> None:
    s = load_settings()
    assert s.vehicle.mass_kg == 20.0 and s.vehicle.izz_kg_m2 == 3.2
    assert s.vehicle.thruster_arm_m == 0.4 and s.api.host == "127.0.0.1"
    assert (s.pipeline.tracker, s.control.controller) == ("nanotrack", "lqr")


def test_yaml_file_then_environment_wins(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "usv.yaml"
    path.write_text("api:\n  port: 9000\nsim:\n  camera:\n    width_px: 1280\n    height_px: 720\n")
    assert load_settings(path).api.port == 9000
    monkeypatch.setenv("USVDASH_API__PORT", "9100")
    s = load_settings(path)
    assert s.api.port == 9100 and s.sim.camera.width_px == 1280


def test_unknown_yaml_key_is_named(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("sim:\n  camera:\n    widht_px: 5\n")
    with pytest.raises(ConfigError, match=r"sim\.camera\.widht_px"):
        load_settings(path)


def test_bad_values_and_missing_files_are_explained(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"sim\.camera\.width_px.*1920"):
        too_wide: dict[str, Any] = {"sim.camera.width_px": 5000}
        load_settings(**too_wide)
    with pytest.raises(ConfigError, match="not found"):
        load_settings(tmp_path / "nope.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_settings(tmp_path / "list.yaml")


def test_with_override_lists_the_fields_of_the_section() -> None:
    s = load_settings()
    assert with_override(s, "sim.sea.state", "calm").sim.sea.state == "calm"
    assert s.sim.sea.state == "moderate"  # the original is untouched
    with pytest.raises(ConfigError, match="width_px"):
        with_override(s, "sim.camera.foo", 1)
    with pytest.raises(ConfigError, match="no section 'simm'"):
        with_override(s, "simm.camera.width_px", 1)
