"""All sensors of the robot, built once per world."""

from __future__ import annotations

from explorl.core.config import SensorsConfig
from explorl.sensors.camera import LandmarkCamera
from explorl.sensors.scans import DepthCamera, Lidar
from explorl.world.world import World


class SensorSuite:
    """Depth fan (mapping), lidar (costmaps) and landmark camera (SLAM front end) on a world's truth."""

    def __init__(self, world: World, config: SensorsConfig | None = None):
        self.config = config or SensorsConfig()
        solid = world.solid
        self.depth = DepthCamera(world.truth, solid, self.config.depth)
        self.lidar = Lidar(world.truth, solid, self.config.lidar)
        self.camera = LandmarkCamera(world.truth, solid, world.landmarks.xy, self.config.camera)
