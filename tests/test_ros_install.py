"""Debian's ROS 1 seen from a virtual environment: after the environment's own packages, so
the environment's NumPy (not Debian's) is the one imported."""

import sys
import sysconfig
from pathlib import Path

import numpy
import pytest
from helpers.ros import require_ros

DEBIAN = "/usr/lib/python3/dist-packages"


def test_debian_packages_come_after_the_environment():
    require_ros()
    if sys.prefix == sys.base_prefix:
        pytest.skip("not in a virtual environment: the system Python sees Debian's packages "
                    "by itself")
    import rospy

    own = sysconfig.get_paths()["purelib"]
    assert DEBIAN in sys.path and own in sys.path
    assert sys.path.index(own) < sys.path.index(DEBIAN)
    assert Path(rospy.__file__).is_relative_to(DEBIAN)
    assert not Path(numpy.__file__).is_relative_to(DEBIAN)
    assert Path(numpy.__file__).is_relative_to(sys.prefix)
