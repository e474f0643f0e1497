"""The ``skelgrasp_msgs`` message types, for ROS 1 (genpy, at run time) and for bags (rosbags).

The ``.msg`` files beside this module are the one definition; they parse as ROS 1 and as
ROS 2 message files, so they may also be copied into a catkin or colcon package.
"""

from __future__ import annotations

import functools
from importlib import resources
from typing import Any

PACKAGE = "skelgrasp_msgs"
MESSAGES = ("Grasp", "GraspArray")
"""In dependency order."""

SEPARATOR = "\n" + "=" * 80 + "\n"
"""Between the messages of a concatenated definition (``gendeps --cat``, bags' msgdefs)."""


def message_text(name: str) -> str:
    """The ``.msg`` text of ``skelgrasp_msgs/<name>``."""
    return (resources.files("skelgrasp.ros") / "msg" / f"{name}.msg").read_text()


@functools.cache
def ros1_classes() -> dict[str, type]:
    """The ROS 1 (genpy) classes of ``skelgrasp_msgs``, by type name (``skelgrasp_msgs/Grasp``).

    Generated at run time by ``genpy.dynamic`` from the ``.msg`` files and the installed
    definitions of their dependencies (no catkin build)."""
    from genpy.dynamic import generate_dynamic
    from geometry_msgs.msg import Pose
    from std_msgs.msg import Header

    grasp = message_text("Grasp")
    deps = (f"MSG: {PACKAGE}/Grasp\n{grasp}{SEPARATOR}MSG: std_msgs/Header\n"
            f"{Header._full_text}{SEPARATOR}MSG: geometry_msgs/Pose\n{Pose._full_text}")
    classes = generate_dynamic(f"{PACKAGE}/GraspArray",
                               message_text("GraspArray") + SEPARATOR + deps)
    return {f"{PACKAGE}/{name}": classes[f"{PACKAGE}/{name}"] for name in MESSAGES}


def register_rosbags(typestore: Any) -> None:
    """Add the ``skelgrasp_msgs`` types to a rosbags typestore (ROS 1 or ROS 2)."""
    from rosbags.typesys import get_types_from_msg

    for name in MESSAGES:
        typestore.register(get_types_from_msg(message_text(name), f"{PACKAGE}/msg/{name}"))
