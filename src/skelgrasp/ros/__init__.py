"""ROS interfaces: the ``skelgrasp`` ROS 1 node and the ``skelgrasp_msgs`` types.

Importing this package needs no ROS; :mod:`skelgrasp.ros.node` needs rospy (Debian's
``python3-rospy``), :mod:`skelgrasp.ros.definitions` genpy for ROS 1 or rosbags for bags.
"""
