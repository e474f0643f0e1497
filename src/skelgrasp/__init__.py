"""skelgrasp: training-free top-down grasp detection from one RGB-D frame."""

from skelgrasp.config import DetectorConfig
from skelgrasp.detector import GraspDetector
from skelgrasp.types import (
    KINECT_V1,
    WSG50,
    CameraIntrinsics,
    Candidate,
    Detection,
    Grasp,
    GraspPose,
    GraspRect,
    GripperSpec,
    ObjectRegion,
)

__all__ = [
    "KINECT_V1",
    "WSG50",
    "CameraIntrinsics",
    "Candidate",
    "Detection",
    "DetectorConfig",
    "Grasp",
    "GraspDetector",
    "GraspPose",
    "GraspRect",
    "GripperSpec",
    "ObjectRegion",
]
