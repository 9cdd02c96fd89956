"""A trial recorded with ``--record``, exported with ``usvdash export-ros2``, read back with ``rosbags``.

``rosbags`` is a reader usvdash does not write with (the export writes with ``mcap`` and
``mcap-ros2-support``'s CDR encoder): it parses ``metadata.yaml``, takes the message definitions
from the bag itself and decodes every message. The source recording is read with the ``mcap``
library's own reader, not usvdash's.
"""

from __future__ import annotations

import json
import math
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from scipy.spatial.transform import Rotation

from usvdash.cli import main

pytest.importorskip("rosbags", reason="the ros2 extra is not installed: pip install -e '.[ros2]'")
pytest.importorskip("mcap_ros2", reason="the ros2 extra is not installed: pip install -e '.[ros2]'")

from rosbags.highlevel import AnyReader  # noqa: E402

EXPECTED_TYPES = {
    "/camera/image/compressed": "sensor_msgs/msg/CompressedImage",
    "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
    "/camera/detections": "vision_msgs/msg/Detection2DArray",
    "/camera/truth": "vision_msgs/msg/Detection2DArray",
    "/lidar/scan": "sensor_msgs/msg/LaserScan",
    "/odom": "nav_msgs/msg/Odometry",
    "/usvdash/wrench": "geometry_msgs/msg/WrenchStamped",
    "/thrusters/left/thrust": "std_msgs/msg/Float64",
    "/thrusters/right/thrust": "std_msgs/msg/Float64",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/rosout": "rcl_interfaces/msg/Log",
}


def _ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class Source:
    """The recording as the ``mcap`` library reads it: counts, and messages per topic."""

    def __init__(self, path: Path) -> None:
        self.counts: Counter[str] = Counter()
        self.messages: dict[str, list[tuple[int, Any]]] = defaultdict(list)
        self.metadata: dict[str, dict[str, str]] = {}
        with path.open("rb") as f:
            reader = make_reader(f)
            for _schema, channel, message in reader.iter_messages(log_time_order=True):
                self.counts[channel.topic] += 1
                self.messages[channel.topic].append((message.log_time, json.loads(message.data)))
            for record in reader.iter_metadata():
                self.metadata[record.name] = dict(record.metadata)


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> tuple[Source, Path, list[tuple[str, str, int, Any]]]:
    tmp = tmp_path_factory.mktemp("ros2")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("USVDASH_RECORDING__ENABLED", "true")  # tests/conftest.py switches it off
        args = ["trial", "--scenario", "gap", "--sea", "calm", "--controller", "pid", "--tracker", "oracle",
                "--seeds", "1", "--duration-s", "3", "--workers", "1", "--out", str(tmp), "--record"]
        assert main(args) == 0
    files = sorted((tmp / "recordings").glob("*.mcap"))
    assert len(files) == 1, files
    bag = tmp / "bag"
    assert main(["export-ros2", str(files[0]), str(bag)]) == 0
    assert (bag / "metadata.yaml").is_file() and (bag / "bag_0.mcap").is_file()
    read: list[tuple[str, str, int, Any]] = []
    with AnyReader([bag]) as reader:  # types from the bag's own message definitions
        for connection, timestamp, raw in reader.messages():
            read.append((connection.topic, connection.msgtype, timestamp,
                         reader.deserialize(raw, connection.msgtype)))
    return Source(files[0]), bag, read


def test_every_message_deserialises_as_its_ros2_type(exported: Any) -> None:
    _source, _bag, read = exported
    types = {topic: msgtype for topic, msgtype, _, _ in read}
    assert types == EXPECTED_TYPES
    for topic, msgtype, _, msg in read:
        assert msg.__msgtype__ == msgtype, topic


def test_image_and_odometry_counts_equal_the_loops(exported: Any) -> None:
    source, _bag, read = exported
    counts = Counter(topic for topic, _, _, _ in read)
    loop = json.loads(source.metadata["usvdash.stats"]["counts"])  # what the recorder was handed and wrote
    assert source.counts["/camera/image"] == loop["/camera/image"] == 90  # 3 s at 30 fps
    assert source.counts["/usvdash/nav"] == loop["/usvdash/nav"] == 150  # 3 s at 50 Hz
    assert counts["/camera/image/compressed"] == source.counts["/camera/image"]
    assert counts["/camera/camera_info"] == counts["/camera/detections"] == source.counts["/usvdash/frame"]
    assert counts["/odom"] == source.counts["/usvdash/nav"]
    assert counts["/lidar/scan"] == source.counts["/lidar/scan"] > 0
    assert counts["/usvdash/wrench"] == source.counts["/usvdash/wrench"]
    assert counts["/thrusters/left/thrust"] == counts["/thrusters/right/thrust"] == source.counts["/usvdash/thrust"]
    assert counts["/rosout"] == source.counts["/usvdash/events"] > 0
    assert counts["/tf_static"] == 1


def test_stamps_increase_per_topic_and_are_the_bags_times(exported: Any) -> None:
    _source, _bag, read = exported
    stamps: dict[str, list[int]] = defaultdict(list)
    for topic, _, timestamp, msg in read:
        if hasattr(msg, "header"):
            stamps[topic].append(_ns(msg.header.stamp))
            assert _ns(msg.header.stamp) == timestamp, topic
        elif hasattr(msg, "transforms"):
            assert {_ns(t.header.stamp) for t in msg.transforms} == {timestamp}, topic
            stamps[topic].append(timestamp)
        elif hasattr(msg, "stamp"):
            stamps[topic].append(_ns(msg.stamp))
    for topic in ("/camera/image/compressed", "/camera/camera_info", "/odom", "/lidar/scan", "/usvdash/wrench"):
        s = stamps[topic]
        assert len(s) > 10 and all(b > a for a, b in zip(s, s[1:], strict=False)), f"{topic}: not increasing"
    for topic in ("/tf", "/rosout"):  # /tf: the USV and the target, sometimes at the same instant
        s = stamps[topic]
        assert all(b >= a for a, b in zip(s, s[1:], strict=False)), f"{topic}: going back"


def _tree(read: list[tuple[str, str, int, Any]]) -> dict[str, str]:
    parents: dict[str, str] = {}
    for topic, _, _, msg in read:
        if topic in ("/tf", "/tf_static"):
            for t in msg.transforms:
                previous = parents.setdefault(t.child_frame_id, t.header.frame_id)
                assert previous == t.header.frame_id, f"{t.child_frame_id} has two parents"
    return parents


def test_every_frame_id_is_in_one_tf_tree_rooted_at_map(exported: Any) -> None:
    _source, _bag, read = exported
    parents = _tree(read)
    frames = set(parents) | set(parents.values())
    for frame in parents:  # every frame reaches map, without a cycle
        seen, f = [frame], frame
        while f in parents:
            f = parents[f]
            assert f not in seen, f"a cycle: {seen}"
            seen.append(f)
        assert f == "map", seen
    assert parents["odom"] == "map" and parents["base_link"] == "odom"  # REP 105
    used = set()
    for _topic, _, _, msg in read:
        if hasattr(msg, "header"):
            used.add(msg.header.frame_id)
        if hasattr(msg, "child_frame_id"):
            used.add(msg.child_frame_id)
        for d in getattr(msg, "detections", []):
            used.add(d.header.frame_id)
    assert used <= frames, used - frames
    assert {"camera_optical_frame", "lidar_link", "odom", "base_link"} <= used


def test_the_camera_optical_frame_looks_forward_z_forward_x_right_y_down(exported: Any) -> None:
    """REP 103: a point ahead of the bow lies on the optical z axis, one to port at -x, the sea below at +y."""
    _source, _bag, read = exported
    statics = {t.child_frame_id: t for topic, _, _, msg in read if topic == "/tf_static" for t in msg.transforms}

    def pose(frame: str) -> tuple[Rotation, np.ndarray]:
        tr = statics[frame].transform
        q = tr.rotation
        return Rotation.from_quat([q.x, q.y, q.z, q.w]), np.array([tr.translation.x, tr.translation.y,
                                                                   tr.translation.z])

    r_link, t_link = pose("camera_link")  # in base_link
    r_opt, t_opt = pose("camera_optical_frame")  # in camera_link

    def in_optical(p_base: list[float]) -> np.ndarray:
        p_link = r_link.inv().apply(np.asarray(p_base) - t_link)
        return np.asarray(r_opt.inv().apply(p_link - t_opt))

    height = t_link[2]
    assert height > 0
    np.testing.assert_allclose(in_optical([10.0, 0.0, height]), [0.0, 0.0, 10.0], atol=1e-9)
    np.testing.assert_allclose(in_optical([10.0, 1.0, height]), [-1.0, 0.0, 10.0], atol=1e-9)  # port = left
    np.testing.assert_allclose(in_optical([10.0, 0.0, 0.0]), [0.0, height, 10.0], atol=1e-9)  # below = +y


def test_messages_carry_the_recorded_values(exported: Any) -> None:
    source, _bag, read = exported
    by_topic: dict[str, list[Any]] = defaultdict(list)
    for topic, _, _, msg in read:
        by_topic[topic].append(msg)
    # the JPEGs as recorded, and they decode
    import base64

    jpegs = [base64.b64decode(body["data"]) for _, body in source.messages["/camera/image"]]
    images = by_topic["/camera/image/compressed"]
    assert images[0].format == "jpeg" and bytes(images[0].data) == jpegs[0] and bytes(images[-1].data) == jpegs[-1]
    assert cv2.imdecode(np.asarray(images[-1].data, np.uint8), cv2.IMREAD_COLOR) is not None
    # intrinsics and the box
    frame = source.messages["/usvdash/frame"][-1][1]
    info = by_topic["/camera/camera_info"][-1]
    assert (info.width, info.height) == (frame["width"], frame["height"])
    np.testing.assert_allclose(info.k, [frame["fx_px"], 0, frame["cx_px"], 0, frame["fy_px"], frame["cy_px"], 0, 0, 1])
    det = by_topic["/camera/detections"][-1].detections
    assert frame["box"] is not None and len(det) == 1
    x, y, w, h = frame["box"]
    assert (det[0].bbox.center.position.x, det[0].bbox.center.position.y) == pytest.approx((x + w / 2, y + h / 2))
    assert (det[0].bbox.size_x, det[0].bbox.size_y) == pytest.approx((w, h))
    # navigation: ENU position, heading CCW from east as the yaw of base_link
    nav = source.messages["/usvdash/nav"][-1][1]
    odom = by_topic["/odom"][-1]
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    assert (p.x, p.y) == pytest.approx((nav["x_m"], nav["y_m"]))
    yaw, pitch, roll = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_euler("ZYX")
    assert (yaw, pitch, roll) == pytest.approx((nav["psi_rad"], nav["pitch_rad"], nav["roll_rad"]), abs=1e-9)
    assert odom.twist.twist.linear.x == pytest.approx(nav["u_m_s"])
    assert odom.twist.twist.angular.z == pytest.approx(nav["r_rad_s"])
    # thrust
    thrust = source.messages["/usvdash/thrust"][-1][1]
    assert by_topic["/thrusters/left/thrust"][-1].data == thrust["left_n"]
    assert by_topic["/thrusters/right/thrust"][-1].data == thrust["right_n"]
    wrench = source.messages["/usvdash/wrench"][-1][1]
    assert by_topic["/usvdash/wrench"][-1].wrench.force.x == pytest.approx(wrench["t1_n"])


def test_beams_with_no_return_are_plus_infinity(exported: Any) -> None:
    """REP 117: no return is +inf; returns keep their recorded range, inside [range_min, range_max]."""
    source, _bag, read = exported
    settings = json.loads(source.metadata["usvdash"]["settings"])["sim"]["lidar"]
    scans = [msg for topic, _, _, msg in read if topic == "/lidar/scan"]
    recorded = source.messages["/lidar/scan"]
    hits = 0
    for scan, (_, body) in zip(scans, recorded, strict=True):
        assert scan.range_min == pytest.approx(settings["range_min_m"])
        assert scan.range_max == pytest.approx(settings["range_max_m"])
        ranges = np.asarray(scan.ranges, dtype=np.float64)
        assert ranges.size == len(body["ranges"])
        assert scan.angle_min + scan.angle_increment * (ranges.size - 1) == pytest.approx(scan.angle_max, abs=1e-5)
        hit = np.asarray(body["intensities"]) > 0
        assert np.all(np.isposinf(ranges[~hit]))
        np.testing.assert_allclose(ranges[hit], np.asarray(body["ranges"], dtype=np.float64)[hit], atol=1e-5)
        assert np.all((ranges[hit] >= scan.range_min) & (ranges[hit] <= scan.range_max))
        hits += int(hit.sum())
    assert hits > 0 and not math.isnan(scans[0].scan_time)
