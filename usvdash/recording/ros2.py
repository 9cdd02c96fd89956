"""A usvdash recording as a ROS 2 bag: a rosbag2 folder (``metadata.yaml`` + one MCAP file, CDR).

``export_ros2(src, out)`` reads the recording in file order (a file cut short by a kill is read
up to its last whole chunk; a first pass stops at the first LiDAR sweep, for its mount), and
writes each message as its ROS 2 type with ``mcap-ros2-support`` (the ``ros2`` extra). Header
stamps and the bag's times are the recording's log times (the loop's one clock on Unix time,
docs/recording.md); frames follow REP 103/105 (``usvdash.recording.ros2_frames``). The table of
topics is in docs/recording.md.
"""

from __future__ import annotations

import base64
import heapq
import json
import math
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from usvdash.config import CameraSettings, LidarSettings, VehicleSettings
from usvdash.errors import ConfigError
from usvdash.recording import records as R
from usvdash.recording import ros2_frames as F
from usvdash.recording import ros2_msgs as M
from usvdash.recording.reader import Message, ReadResult, iter_messages

BAG_VERSION = 8
"""rosbag2's metadata version (as Jazzy writes it; Humble reads it too)."""

IMAGE = "/camera/image/compressed"
CAMERA_INFO = "/camera/camera_info"
DETECTIONS = "/camera/detections"
TRUTH = "/camera/truth"
SCAN = "/lidar/scan"
ODOM = "/odom"
WRENCH = "/usvdash/wrench"
THRUST_LEFT = "/thrusters/left/thrust"
THRUST_RIGHT = "/thrusters/right/thrust"
TF = "/tf"
TF_STATIC = "/tf_static"
ROSOUT = "/rosout"

TOPIC_TYPES: dict[str, str] = {
    IMAGE: M.COMPRESSED_IMAGE, CAMERA_INFO: M.CAMERA_INFO, DETECTIONS: M.DETECTIONS, TRUTH: M.DETECTIONS,
    SCAN: M.LASER_SCAN, ODOM: M.ODOMETRY, WRENCH: M.WRENCH_STAMPED, THRUST_LEFT: M.FLOAT64,
    THRUST_RIGHT: M.FLOAT64, TF: M.TF, TF_STATIC: M.TF, ROSOUT: M.LOG,
}

def _qos(depth: int, durability: int) -> str:
    """One offered QoS profile as rosbag2 (version 8) writes it: keep last ``depth``, reliable."""
    return yaml.safe_dump([{
        "history": 1, "depth": depth, "reliability": 1, "durability": durability,
        "deadline": {"sec": 0, "nsec": 0}, "lifespan": {"sec": 0, "nsec": 0}, "liveliness": 1,
        "liveliness_lease_duration": {"sec": 0, "nsec": 0}, "avoid_ros_namespace_conventions": False}])


TRANSIENT_LOCAL, VOLATILE = 1, 2
QOS: dict[str, str] = {t: _qos(1, TRANSIENT_LOCAL) if t == TF_STATIC else _qos(10, VOLATILE) for t in TOPIC_TYPES}
"""What ``ros2 bag play`` offers: reliable (which best-effort subscribers accept too), volatile,
except ``/tf_static``: transient local, so a viewer that starts late still gets the mounts."""

UNKNOWN_POSITION_VARIANCE_M2 = 1e9
"""Odometry's x/y variance when the recording has no position (the pose is then 0, 0)."""

REORDER_WINDOW_S = 5.0
"""How far out of time order the recording's messages may come (seconds of log time)."""

INFO, WARN = 20, 30  # rcl_interfaces/msg/Log levels


@dataclass(frozen=True)
class Ros2Export:
    """What ``export_ros2`` wrote."""

    folder: Path
    mcap: Path
    counts: dict[str, int]
    """Messages per ROS 2 topic."""
    source_counts: dict[str, int]
    """Messages per usvdash topic read from the recording."""
    complete: bool
    """The recording ended cleanly (False: it was cut short and read up to its last whole chunk)."""
    late: int
    """Messages written out of time order (more than ``REORDER_WINDOW_S`` late in the recording)."""


@dataclass(frozen=True)
class _Mounts:
    camera_height_m: float
    thruster_arm_m: float
    range_min_m: float
    range_max_m: float
    scan_time_s: float


def _mounts(settings_json: str | None) -> _Mounts:
    """The sensor mounts and limits from the recording's settings (defaults where it has none)."""
    s: dict[str, Any] = json.loads(settings_json) if settings_json else {}
    sim = s.get("sim") or {}
    camera = CameraSettings.model_validate(sim.get("camera") or {})
    lidar = LidarSettings.model_validate(sim.get("lidar") or {})
    vehicle = VehicleSettings.model_validate(s.get("vehicle") or {})
    return _Mounts(camera.mount_height_m, vehicle.thruster_arm_m, lidar.range_min_m, lidar.range_max_m,
                   1.0 / lidar.rate_hz)


def _header(ns: int, frame_id: str) -> dict[str, Any]:
    return {"stamp": F.stamp(ns), "frame_id": frame_id}


def _camera_info(ns: int, f: dict[str, Any]) -> dict[str, Any]:
    fx, fy, cx, cy = f["fx_px"], f["fy_px"], f["cx_px"], f["cy_px"]
    return {"header": _header(ns, F.CAMERA_OPTICAL), "height": f["height"], "width": f["width"],
            "distortion_model": "plumb_bob", "d": [0.0] * 5,
            "k": [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0], "r": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            "p": [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0], "binning_x": 0, "binning_y": 0,
            "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}


def _detections(ns: int, box: list[float] | None, class_id: str, score: float | None) -> dict[str, Any]:
    """A ``Detection2DArray``: the box (pixels, centre and size) or nothing."""
    detections = []
    if box is not None:
        x, y, w, h = box
        detections.append({
            "header": _header(ns, F.CAMERA_OPTICAL), "id": class_id,
            "results": [{"hypothesis": {"class_id": class_id, "score": 0.0 if score is None else score},
                         "pose": {"pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": F.IDENTITY},
                                  "covariance": [0.0] * 36}}],
            "bbox": {"center": {"position": {"x": x + w / 2, "y": y + h / 2}, "theta": 0.0},
                     "size_x": w, "size_y": h}})
    return {"header": _header(ns, F.CAMERA_OPTICAL), "detections": detections}


def no_return_as_inf(ranges: list[float | None], intensities: list[float] | None,
                     range_min_m: float, range_max_m: float) -> list[float]:
    """REP 117: a beam with no return is +inf. A recorded beam has none when its intensity is 0,
    or its range is missing, not finite or outside ``[range_min_m, range_max_m]``."""
    out = []
    for i, r in enumerate(ranges):
        hit = r is not None and math.isfinite(r) and range_min_m <= r <= range_max_m
        if intensities is not None and len(intensities) == len(ranges):
            hit = hit and intensities[i] > 0
        out.append(float(r) if hit and r is not None else math.inf)
    return out


def _laser_scan(ns: int, scan: dict[str, Any], m: _Mounts) -> dict[str, Any]:
    ranges = scan.get("ranges") or []
    intensities = scan.get("intensities")
    start, end = float(scan["start_angle"]), float(scan["end_angle"])
    step = (end - start) / (len(ranges) - 1) if len(ranges) > 1 else 0.0
    return {"header": _header(ns, F.LIDAR_LINK), "angle_min": start, "angle_max": end, "angle_increment": step,
            "time_increment": 0.0, "scan_time": m.scan_time_s, "range_min": m.range_min_m,
            "range_max": m.range_max_m,
            "ranges": no_return_as_inf(ranges, intensities, m.range_min_m, m.range_max_m),
            "intensities": [float(v) for v in intensities or []]}


def _odometry(ns: int, nav: dict[str, Any]) -> dict[str, Any]:
    """The nav record as ``odom -> base_link``: pose in ``odom`` (ENU), twist in ``base_link`` (FLU)."""
    known = nav.get("x_m") is not None and nav.get("y_m") is not None
    cov = [0.0] * 36
    if not known:
        cov[0] = cov[7] = UNKNOWN_POSITION_VARIANCE_M2
    pose = {"position": {"x": nav["x_m"] if known else 0.0, "y": nav["y_m"] if known else 0.0, "z": 0.0},
            "orientation": F.quaternion_xyzw(nav["psi_rad"], nav["pitch_rad"], nav["roll_rad"])}
    return {"header": _header(ns, F.ODOM), "child_frame_id": F.BASE_LINK,
            "pose": {"pose": pose, "covariance": cov},
            "twist": {"twist": {"linear": {"x": nav["u_m_s"], "y": 0.0, "z": 0.0},
                                "angular": {"x": 0.0, "y": 0.0, "z": nav["r_rad_s"]}},
                      "covariance": [0.0] * 36}}


def _odom_tf(ns: int, odom: dict[str, Any]) -> dict[str, Any]:
    p = odom["pose"]["pose"]
    xyz = (p["position"]["x"], p["position"]["y"], p["position"]["z"])
    return {"transforms": [F.transform(ns, F.ODOM, F.BASE_LINK, xyz, p["orientation"])]}


class _Bag:
    """The MCAP file: one schema per type, one channel per topic (with its QoS, as rosbag2 writes
    them), messages in time order.

    The recording's file order is not its time order across topics (a frame is written after the
    control periods that ran while it was perceived), and readers that merge chunks by time need it
    to be, so messages wait in a heap until ``REORDER_WINDOW_S`` newer ones have come. Messages are
    encoded to CDR by ``mcap-ros2-support`` from the definitions' text.
    """

    def __init__(self, path: Path) -> None:
        from importlib.metadata import version

        from mcap.writer import CompressionType, Writer
        from mcap_ros2._dynamic import serialize_dynamic  # what mcap_ros2.writer.Writer encodes with

        self._stream = path.open("wb")
        self._writer = Writer(self._stream, compression=CompressionType.LZ4)
        self._writer.start(profile="ros2", library=f"usvdash, mcap-ros2-support {version('mcap-ros2-support')}")
        schemas, self._encoders = {}, {}
        for msgtype in dict.fromkeys(TOPIC_TYPES.values()):
            text = M.message_definition(msgtype)
            schemas[msgtype] = self._writer.register_schema(msgtype, "ros2msg", text.encode())
            self._encoders[msgtype] = serialize_dynamic(msgtype, text)[msgtype]
        self._channels = {t: self._writer.register_channel(t, "cdr", schemas[msgtype],
                                                           {"offered_qos_profiles": QOS[t]})
                          for t, msgtype in TOPIC_TYPES.items()}
        self._heap: list[tuple[int, int, str, int, dict[str, Any]]] = []
        self._pushed = 0
        self._newest_ns: int | None = None
        self.counts: Counter[str] = Counter({t: 0 for t in TOPIC_TYPES})
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        self.late = 0
        """Messages that came more than the window late and were written out of order."""

    def write(self, topic: str, ns: int, publish_ns: int, message: dict[str, Any]) -> None:
        heapq.heappush(self._heap, (ns, self._pushed, topic, publish_ns, message))
        self._pushed += 1
        self._newest_ns = ns if self._newest_ns is None else max(self._newest_ns, ns)
        self._drain(self._newest_ns - int(REORDER_WINDOW_S * 1e9))

    def _drain(self, until_ns: int | None) -> None:
        while self._heap and (until_ns is None or self._heap[0][0] <= until_ns):
            ns, _, topic, publish_ns, message = heapq.heappop(self._heap)
            if self.last_ns is not None and ns < self.last_ns:
                self.late += 1
            data = self._encoders[TOPIC_TYPES[topic]](message)
            self._writer.add_message(self._channels[topic], log_time=ns, data=data, publish_time=publish_ns,
                                     sequence=self.counts[topic])
            self.counts[topic] += 1
            self.first_ns = ns if self.first_ns is None else min(self.first_ns, ns)
            self.last_ns = ns if self.last_ns is None else max(self.last_ns, ns)

    def close(self) -> None:
        self._drain(None)
        self._writer.finish()
        self._stream.close()


def _metadata(mcap: Path, bag: _Bag, custom: dict[str, str]) -> dict[str, Any]:
    """``metadata.yaml`` as rosbag2 writes it (version 8)."""
    start = bag.first_ns or 0
    duration = (bag.last_ns or 0) - start
    total = sum(bag.counts.values())
    topics = [{"topic_metadata": {"name": t, "type": TOPIC_TYPES[t], "serialization_format": "cdr",
                                  "offered_qos_profiles": QOS[t],
                                  "type_description_hash": ""},
               "message_count": n} for t, n in bag.counts.items()]  # in channel id order
    return {"rosbag2_bagfile_information": {
        "version": BAG_VERSION, "storage_identifier": "mcap", "relative_file_paths": [mcap.name],
        "duration": {"nanoseconds": duration}, "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total, "topics_with_message_count": topics, "compression_format": "",
        "compression_mode": "", "files": [{"path": mcap.name, "starting_time": {"nanoseconds_since_epoch": start},
                                            "duration": {"nanoseconds": duration}, "message_count": total}],
        "custom_data": custom, "ros_distro": ""}}


def export_ros2(source: Path | str, out: Path | str) -> Ros2Export:
    """Write ``source`` (a usvdash MCAP recording) as the rosbag2 folder ``out``.

    Args:
        source: the recording (one file of a run; a rotated run gives one bag per file).
        out: the bag folder to create; it must not exist, or be empty.

    Returns:
        The folder, its MCAP file and the message counts.

    Raises:
        ConfigError: ``source`` is missing or unreadable, or ``out`` is a non-empty folder.
        ModuleNotFoundError: the ``ros2`` extra (``mcap-ros2-support``, ``rosbags``) is missing.
    """
    src, folder = Path(source), Path(out)
    if not src.is_file():
        raise ConfigError(f"recording '{src}' not found")
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise ConfigError(f"export-ros2: OUT '{folder}' exists and is not an empty folder; choose a new one")
    lidar = _lidar_mount(src)  # reads the file first: one that is not MCAP is refused here
    folder.mkdir(parents=True, exist_ok=True)
    mcap = folder / f"{folder.name}_0.mcap"
    bag = _Bag(mcap)
    result = ReadResult()
    try:
        source_counts = _convert(iter_messages(src, result=result), result, bag, lidar)
    finally:
        bag.close()
    custom = {"usvdash_source": src.name, "usvdash_complete": str(result.complete).lower()}
    (folder / "metadata.yaml").write_text(yaml.safe_dump(_metadata(mcap, bag, custom), sort_keys=False))
    return Ros2Export(folder, mcap, dict(bag.counts), dict(source_counts), result.complete, bag.late)


_Mount = tuple[tuple[float, float, float], dict[str, float]]


def _lidar_mount(src: Path) -> _Mount:
    """The pose of the first LiDAR sweep in the USV's frame (none: the body's origin)."""
    for m in iter_messages(src, topics=[R.SCAN.name]):
        pose = m.json().get("pose") or {}
        pos = pose.get("position") or {}
        xyz = (float(pos.get("x", 0.0)), float(pos.get("y", 0.0)), float(pos.get("z", 0.0)))
        return xyz, dict(pose.get("orientation") or F.IDENTITY)
    return (0.0, 0.0, 0.0), F.IDENTITY


def _convert(messages: Iterator[Message], result: ReadResult, bag: _Bag, lidar: _Mount) -> Counter[str]:
    """Each recorded message as its ROS 2 messages; ``/tf_static`` once, at the first message."""
    counts: Counter[str] = Counter()
    mounts: _Mounts | None = None

    def settings() -> _Mounts:
        nonlocal mounts
        if mounts is None:  # the usvdash metadata record opens the file
            mounts = _mounts(result.metadata.get("usvdash", {}).get("settings"))
        return mounts

    handlers: dict[str, Callable[[Message, dict[str, Any]], None]] = {}

    def image(m: Message, body: dict[str, Any]) -> None:
        bag.write(IMAGE, m.log_time_ns, m.publish_time_ns,
                  {"header": _header(m.log_time_ns, F.CAMERA_OPTICAL), "format": body.get("format", "jpeg"),
                   "data": base64.b64decode(body["data"])})

    def frame(m: Message, f: dict[str, Any]) -> None:
        ns, pub = m.log_time_ns, m.publish_time_ns
        bag.write(CAMERA_INFO, ns, pub, _camera_info(ns, f))
        bag.write(DETECTIONS, ns, pub, _detections(ns, f.get("box"), "target", f.get("score")))
        if result.metadata.get("usvdash", {}).get("simulated") == "True":  # empty when out of view
            bag.write(TRUTH, ns, pub, _detections(ns, f.get("truth_box"), "truth", 1.0))

    def nav(m: Message, n: dict[str, Any]) -> None:
        odom = _odometry(m.log_time_ns, n)
        bag.write(ODOM, m.log_time_ns, m.publish_time_ns, odom)
        bag.write(TF, m.log_time_ns, m.publish_time_ns, _odom_tf(m.log_time_ns, odom))

    def scan(m: Message, s: dict[str, Any]) -> None:
        bag.write(SCAN, m.log_time_ns, m.publish_time_ns, _laser_scan(m.log_time_ns, s, settings()))

    def wrench(m: Message, w: dict[str, Any]) -> None:
        bag.write(WRENCH, m.log_time_ns, m.publish_time_ns,
                  {"header": _header(m.log_time_ns, F.BASE_LINK),
                   "wrench": {"force": {"x": w["t1_n"], "y": 0.0, "z": 0.0},
                              "torque": {"x": 0.0, "y": 0.0, "z": w["t2_n"] * settings().thruster_arm_m}}})

    def thrust(m: Message, t: dict[str, Any]) -> None:
        bag.write(THRUST_LEFT, m.log_time_ns, m.publish_time_ns, {"data": t["left_n"]})
        bag.write(THRUST_RIGHT, m.log_time_ns, m.publish_time_ns, {"data": t["right_n"]})

    def telemetry(m: Message, t: dict[str, Any]) -> None:
        target = t.get("target")
        if target is not None:
            tf = F.transform(m.log_time_ns, F.MAP, F.TARGET, (target["x_m"], target["y_m"], 0.0),
                             F.quaternion_xyzw(target["psi_rad"]))
            bag.write(TF, m.log_time_ns, m.publish_time_ns, {"transforms": [tf]})

    def event(m: Message, e: dict[str, Any]) -> None:
        level = WARN if "E-STOP" in e["text"].upper() else INFO
        bag.write(ROSOUT, m.log_time_ns, m.publish_time_ns,
                  {"stamp": F.stamp(m.log_time_ns), "level": level, "name": f"usvdash.{e['source']}",
                   "msg": e["text"], "file": "", "function": "", "line": 0})

    handlers.update({R.IMAGE.name: image, R.FRAME.name: frame, R.NAV.name: nav, R.SCAN.name: scan,
                     R.WRENCH.name: wrench, R.THRUST.name: thrust, R.TELEMETRY.name: telemetry,
                     R.EVENTS.name: event})
    for m in messages:
        if not counts:
            statics = F.static_transforms(m.log_time_ns, camera_height_m=settings().camera_height_m,
                                          lidar_xyz=lidar[0], lidar_rotation=lidar[1])
            bag.write(TF_STATIC, m.log_time_ns, m.publish_time_ns, {"transforms": statics})
        counts[m.topic] += 1
        handler = handlers.get(m.topic)
        if handler is not None:
            handler(m, m.json())
    if not counts:
        raise ConfigError("export-ros2: the recording holds no messages")
    return counts
