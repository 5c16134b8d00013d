"""The robot: differential-drive kinematics with limits, collision checking, noisy odometry."""

from explorl.robot.kinematics import DiffDriveRobot, RobotState, integrate_unicycle
from explorl.robot.odometry import Odometry, compose_motion, decompose_motion

__all__ = [
    "DiffDriveRobot",
    "Odometry",
    "RobotState",
    "compose_motion",
    "decompose_motion",
    "integrate_unicycle",
]
