"""Plug-in names and parameters are checked when the settings load: a typo fails in
``load_settings`` naming the field and the valid choices, not inside the server later."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from usvdash.config import load_settings, with_override
from usvdash.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(("overrides", "message"), [
    ({"pipeline.tracker": "csrt2"},
     r"^pipeline\.tracker: tracker 'csrt2' unknown; "
     r"choose one of: csrt, fusion, kcf, lightfc, mil, nanotrack, nanotrack-sea, nanotrack3, oracle, siamfc, "
     r"vittrack$"),
    ({"pipeline.tracker_params": {"engin": "opencv"}},
     r"^pipeline\.tracker_params: tracker 'nanotrack' has no parameter 'engin'; choose from: engine, backend, target$"),
    ({"pipeline.tracker_params": {"engine": "tensorrt"}},
     r"pipeline\.tracker_params: tracker 'nanotrack' parameter 'engine': Input should be 'opencv' or 'onnxruntime'"),
    ({"pipeline.tracker": "vittrack", "pipeline.tracker_params": {"tracking_score_threshold": 3.0}},
     r"pipeline\.tracker_params: tracker 'vittrack': tracking_score_threshold must be in \[0, 1\]"),
    ({"pipeline.source": "webcam"},
     r"pipeline\.source: source 'webcam' unknown; choose one of: camera, images, mjpeg, recording, sim, video"),
    ({"pipeline.source": "video"}, r"pipeline\.source_params: source 'video' needs parameter 'path'$"),
    ({"pipeline.source": "video", "pipeline.source_params": {"pth": "a.mp4"}},
     r"pipeline\.source_params: source 'video' has no parameter 'pth'; choose from: path, hfov_deg,"),
    ({"pipeline.source_params": {"fps": 10.0}},
     r"pipeline\.source_params: source 'sim' parameter 'fps' is set by the loop at build time"),
    ({"control.controller": "mpc"}, r"^control\.controller: controller 'mpc' unknown; choose one of: lqr, pid, smc$"),
    ({"control.gains": {"pdi": {"kp_psi_n_rad": 1.0}}},
     r"^control\.gains: controller 'pdi' unknown; choose one of: lqr, pid, smc$"),
    ({"control.gains": {"smc": {"lambda_1": 1.0}}},
     r"^control\.gains\.smc: controller 'smc' has no parameter 'lambda_1'; choose from: .*lambda_1_s"),
    ({"control.gains": {"pid": {"kp_psi_n_rad": -1.0}}},
     r"control\.gains\.pid: pid gain 'kp_psi_n_rad' must be >= 0, got -1\.0"),
    ({"control.actuator": "vesc"}, r"^control\.actuator: actuator 'vesc' unknown; choose one of: can, mavlink, sim$"),
    ({"control.actuator": "can", "control.actuator_params": {"chanel": "vcan0"}},
     r"control\.actuator_params: actuator 'can' has no parameter 'chanel'; choose from: channel, interface,"),
    ({"control.actuator": "can", "control.actuator_params": {"left_id": "one"}},
     r"control\.actuator_params: actuator 'can' parameter 'left_id': Input should be a valid integer.*got 'one'"),
    ({"control.actuator_params": {"world": None}},
     r"control\.actuator_params: actuator 'sim' parameter 'world' is set by the loop"),
])
def test_a_typo_fails_at_load_naming_the_field_and_the_choices(overrides: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load_settings(**overrides)


def test_a_yaml_file_with_typos_names_every_one(tmp_path: Path) -> None:
    path = tmp_path / "boat.yaml"
    path.write_text(
        "pipeline:\n  tracker: nanotrack\n  tracker_params: {engin: opencv}\n"
        "control:\n  actuator: cann\n  gains:\n    pid: {kp: 1.0}\n"
    )
    with pytest.raises(ConfigError) as info:
        load_settings(path)
    assert str(info.value).split("; choose")[0] == (
        "pipeline.tracker_params: tracker 'nanotrack' has no parameter 'engin'"
    )
    assert "control.actuator: actuator 'cann' unknown; choose one of: can, mavlink, sim" in str(info.value)
    assert "control.gains.pid: controller 'pid' has no parameter 'kp'" in str(info.value)


def test_environment_and_cli_overrides_are_checked_too(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("USVDASH_CONTROL__ACTUATOR", "mavlnk")
    with pytest.raises(ConfigError,
                       match="control.actuator: actuator 'mavlnk' unknown; choose one of: can, mavlink, sim"):
        load_settings()
    monkeypatch.delenv("USVDASH_CONTROL__ACTUATOR")
    with pytest.raises(ConfigError, match="pipeline.tracker: tracker 'bogus' unknown; choose one of: csrt"):
        with_override(load_settings(), "pipeline.tracker", "bogus")  # what `serve --tracker bogus` does


def test_good_plugin_settings_load(tmp_path: Path) -> None:
    path = tmp_path / "boat.yaml"
    path.write_text(
        "pipeline:\n"
        "  source: video\n  source_params: {path: clip.mp4, hfov_deg: 70, loop: true}\n"
        "  tracker: nanotrack3\n  tracker_params: {threads: 1, loss: {min_score: 0.5}}\n"
        "control:\n  controller: pid\n  gains: {pid: {kp_psi_n_rad: 40}, lqr: {psi_max_rad: 0.4}}\n"
        "  actuator: can\n  actuator_params: {channel: vcan0, interface: virtual, left_id: 3}\n"
    )
    s = load_settings(path)
    assert s.pipeline.source_params["path"] == "clip.mp4" and s.control.actuator_params["left_id"] == 3
    # overrides are checked together: a source and its parameters may be two of them
    overrides: dict[str, Any] = {"pipeline.source": "images", "pipeline.source_params": {"path": "frames/", "fps": 5}}
    s = load_settings(**overrides)
    assert s.pipeline.source == "images"
    load_settings(**{"pipeline.tracker": "oracle"})  # ground_truth is the trial's to inject


def test_default_settings_import_no_tracker_family_and_no_opencv() -> None:
    code = (
        "import sys\n"
        "from usvdash.config import load_settings\n"
        "load_settings()\n"
        "heavy = [m for m in sys.modules if m == 'cv2' or m.startswith('usvdash.pipeline.trackers.nano')"
        " or m in ('usvdash.control.lqr', 'usvdash.control.pid', 'usvdash.sim.world')]\n"
        "assert not heavy, heavy\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)
