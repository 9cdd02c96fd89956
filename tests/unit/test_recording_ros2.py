"""The ROS 2 export's pieces: REP 103 rotations, REP 117 no-returns, refusals, message definitions."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from usvdash.errors import ConfigError
from usvdash.recording import ros2_frames as F
from usvdash.recording.ros2 import TOPIC_TYPES, export_ros2, no_return_as_inf
from usvdash.sim.camera import BODY_TO_CAM, rot_zyx

angles = st.floats(-math.pi, math.pi, allow_nan=False)
small = st.floats(-0.5, 0.5, allow_nan=False)


@given(angles, small, small)
def test_the_base_link_quaternion_is_the_simulators_body_to_world_rotation(psi: float, pitch: float,
                                                                           roll: float) -> None:
    q = F.quaternion_xyzw(psi, pitch, roll)
    assert q["w"] >= 0
    matrix = Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix()
    np.testing.assert_allclose(matrix, rot_zyx(psi, pitch, roll), atol=1e-12)


def test_the_optical_frame_is_the_simulators_camera_axes() -> None:
    """``usvdash.sim.camera`` projects with OpenCV axes: the optical frame is those axes."""
    q = F.optical_quaternion_xyzw()
    assert (q["x"], q["y"], q["z"], q["w"]) == pytest.approx((-0.5, 0.5, -0.5, 0.5))
    body_from_optical = Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).as_matrix()
    np.testing.assert_allclose(body_from_optical.T, BODY_TO_CAM, atol=1e-12)


def test_a_transform_must_follow_the_tree() -> None:
    with pytest.raises(AssertionError):
        F.transform(0, F.MAP, F.BASE_LINK, (0.0, 0.0, 0.0), F.IDENTITY)  # base_link hangs under odom


def test_no_return_is_plus_infinity_and_returns_are_kept() -> None:
    ranges = [0.0, 5.0, None, 31.0, 0.02, 12.5, float("nan")]
    out = no_return_as_inf(ranges, None, 0.04, 30.0)
    assert out[1] == 5.0 and out[5] == 12.5
    assert all(math.isinf(out[i]) and out[i] > 0 for i in (0, 2, 3, 4, 6))
    # intensity 0 is usvdash's own mark of no return
    assert no_return_as_inf([5.0, 6.0], [1.0, 0.0], 0.04, 30.0) == [5.0, math.inf]


def test_every_topic_has_a_definition_a_reader_can_use() -> None:
    pytest.importorskip("rosbags", reason="the ros2 extra is not installed: pip install -e '.[ros2]'")
    from rosbags.typesys import get_types_from_msg

    from usvdash.recording.ros2_msgs import message_definition

    for msgtype in set(TOPIC_TYPES.values()):
        text = message_definition(msgtype)
        first = text.split("\n" + "=" * 80)[0]
        assert msgtype in get_types_from_msg(first, msgtype)


def test_a_missing_recording_and_a_used_folder_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="recording .*missing.mcap' not found"):
        export_ros2(tmp_path / "missing.mcap", tmp_path / "bag")
    src = tmp_path / "a.mcap"
    src.write_bytes(b"not an mcap")
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "x").write_text("x")
    with pytest.raises(ConfigError, match="OUT .*used' exists and is not an empty folder"):
        export_ros2(src, tmp_path / "used")
    with pytest.raises(ConfigError, match="not a readable MCAP file"):
        pytest.importorskip("mcap_ros2", reason="the ros2 extra is not installed: pip install -e '.[ros2]'")
        export_ros2(src, tmp_path / "bag")
    assert not (tmp_path / "bag").exists()  # refused before anything is written
