"""Frames from sensors and their recordings: RealSense cameras
(:mod:`~skelgrasp.sensors.realsense`), ROS bags (:mod:`~skelgrasp.sensors.bags`) and ROS image
messages (:mod:`~skelgrasp.sensors.messages`), each as the :class:`~skelgrasp.io.Frame` the
file readers give."""
