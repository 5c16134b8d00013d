"""Sensors cast on the ground truth: depth fan, lidar, landmark camera (numba kernels)."""

from explorl.sensors.camera import LandmarkCamera, LandmarkObservation
from explorl.sensors.scans import DepthCamera, Lidar, RangeSensor, Scan

__all__ = ["DepthCamera", "LandmarkCamera", "LandmarkObservation", "Lidar", "RangeSensor", "Scan"]
