"""ROS 2 message definitions for the bag export, as the ``ros2msg`` text an MCAP schema holds.

The standard interfaces (``std_msgs``, ``geometry_msgs``, ``sensor_msgs``, ``nav_msgs``,
``tf2_msgs``, ``rcl_interfaces``) come from ``rosbags``' ROS 2 Humble type store; ``vision_msgs``
(4.x, as released for Humble and later) is not in it, so its few definitions are written out here.
A bag reader needs the full text (the type and every type it uses) to decode CDR without ROS.
"""

from __future__ import annotations

from functools import cache

VISION_MSGS: dict[str, str] = {
    "vision_msgs/msg/Point2D": "float64 x\nfloat64 y\n",
    "vision_msgs/msg/Pose2D": "vision_msgs/Point2D position\nfloat64 theta\n",
    "vision_msgs/msg/BoundingBox2D": "vision_msgs/Pose2D center\nfloat64 size_x\nfloat64 size_y\n",
    "vision_msgs/msg/ObjectHypothesis": "string class_id\nfloat64 score\n",
    "vision_msgs/msg/ObjectHypothesisWithPose":
        "vision_msgs/ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n",
    "vision_msgs/msg/Detection2D":
        "std_msgs/Header header\nvision_msgs/ObjectHypothesisWithPose[] results\n"
        "vision_msgs/BoundingBox2D bbox\nstring id\n",
    "vision_msgs/msg/Detection2DArray": "std_msgs/Header header\nvision_msgs/Detection2D[] detections\n",
}
"""vision_msgs 4.x (ros-perception/vision_msgs, Apache-2.0), comments left out."""

COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
FLOAT64 = "std_msgs/msg/Float64"
DETECTIONS = "vision_msgs/msg/Detection2DArray"
TF = "tf2_msgs/msg/TFMessage"
LOG = "rcl_interfaces/msg/Log"

TYPES = (COMPRESSED_IMAGE, CAMERA_INFO, LASER_SCAN, ODOMETRY, WRENCH_STAMPED, FLOAT64, DETECTIONS, TF, LOG)


@cache
def message_definition(msgtype: str) -> str:
    """The concatenated definition of ``msgtype`` (``pkg/msg/Name``) and its dependencies.

    Raises:
        ModuleNotFoundError: ``rosbags`` is not installed (the ``ros2`` extra).
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for name, definition in VISION_MSGS.items():
        types.update(get_types_from_msg(definition, name))
    store.register(types)
    text: str = store.generate_msgdef(msgtype, ros_version=2)[0]
    return text
