"""Differential-drive (unicycle) base with speed and acceleration limits and collision checking.

Commands are (v [m/s], w [rad/s]); each step first rate-limits the command by the acceleration limits,
clips it to the speed limits, then integrates the unicycle exactly over ``dt`` (an arc). The footprint
is a disc: a step that would bring the disc into contact with a solid cell of the ground truth is not
taken (the robot stops, ``collided`` is set).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from explorl.core.config import RobotConfig
from explorl.core.types import Pose2, wrap_angle


def integrate_unicycle(pose: Pose2, v: float, w: float, dt: float) -> Pose2:
    """Exact unicycle motion over ``dt`` at constant (v, w)."""
    if abs(w * dt) < 1e-6:  # straight (r = v / w would cancel catastrophically)
        mid = pose.yaw + 0.5 * w * dt
        return Pose2(
            pose.x + v * dt * math.cos(mid), pose.y + v * dt * math.sin(mid), wrap_angle(pose.yaw + w * dt)
        )
    r = v / w
    yaw1 = pose.yaw + w * dt
    return Pose2(
        pose.x + r * (math.sin(yaw1) - math.sin(pose.yaw)),
        pose.y - r * (math.cos(yaw1) - math.cos(pose.yaw)),
        wrap_angle(yaw1),
    )


def _approach(current: float, target: float, max_delta: float) -> float:
    return current + max(-max_delta, min(max_delta, target - current))


@dataclass
class RobotState:
    pose: Pose2
    v: float = 0.0
    """current linear speed [m/s]"""
    w: float = 0.0
    """current angular speed [rad/s]"""
    collided: bool = False
    odometer_m: float = 0.0
    """distance driven so far [m]"""


class DiffDriveRobot:
    """A disc robot on the ground truth; ``clearance_at(x, y)`` gives the distance to solid there [m]."""

    def __init__(self, config: RobotConfig, clearance_at: Callable[[float, float], float], start: Pose2):
        self.config = config
        self.clearance_at = clearance_at
        self.state = RobotState(pose=start)

    @property
    def pose(self) -> Pose2:
        return self.state.pose

    def limit_command(self, v_cmd: float, w_cmd: float, dt: float) -> tuple[float, float]:
        cfg = self.config
        v_min = -cfg.max_linear_speed_mps if cfg.allow_reverse else 0.0
        v_target = min(max(v_cmd, v_min), cfg.max_linear_speed_mps)
        w_target = min(max(w_cmd, -cfg.max_angular_speed_rps), cfg.max_angular_speed_rps)
        v = _approach(self.state.v, v_target, cfg.max_linear_accel_mps2 * dt)
        w = _approach(self.state.w, w_target, cfg.max_angular_accel_rps2 * dt)
        return v, w

    def is_free(self, pose: Pose2) -> bool:
        """Whether the footprint at ``pose`` touches no solid cell."""
        return self.clearance_at(pose.x, pose.y) >= self.config.radius_m

    def step(self, v_cmd: float, w_cmd: float, dt: float) -> RobotState:
        v, w = self.limit_command(v_cmd, w_cmd, dt)
        new_pose = integrate_unicycle(self.state.pose, v, w, dt)
        # check the end pose and the midpoint (a step is <= 0.02 m at the default limits); the midpoint
        # only when the end pose is free
        if v != 0.0 and not (
            self.is_free(new_pose) and self.is_free(integrate_unicycle(self.state.pose, v, w, dt / 2))
        ):
            # blocked: turning in place is still allowed, translation stops
            self.state.collided = True
            turned = integrate_unicycle(self.state.pose, 0.0, w, dt)
            self.state.pose = turned
            self.state.v = 0.0
            self.state.w = w
            return self.state
        self.state.odometer_m += abs(v) * dt
        self.state.pose = new_pose
        self.state.v = v
        self.state.w = w
        self.state.collided = False
        return self.state
