"""The original's SLAM-lost recovery as a small state machine: cancel, turn 180°, drive to a strong
nearby keyframe, resume when tracking is back.

``IDLE -> TURN`` when tracking is lost (and the robot has driven ``recovery_grace_m`` since the last
recovery); ``TURN -> GOTO`` after half a turn, toward the keyframe within ``recovery_keyframe_radius_m``
that observed the most landmarks; back to ``IDLE`` when tracking is OK again, when there is no such
keyframe, or after ``recovery_timeout_s`` of driving.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from enum import StrEnum

import numpy as np

from explorl.core.types import Pose2, wrap_angle
from explorl.cycle.executor import NavigationConfig
from explorl.navigation.follower import PathFollower


class Phase(StrEnum):
    IDLE = "idle"
    TURN = "turn"
    GOTO = "goto"


class LostRecovery:
    """``update`` once per step with the tracking state; ``command`` while :attr:`active`."""

    def __init__(self, nav: NavigationConfig, enabled: bool = True) -> None:
        self.nav = nav
        self.enabled = enabled
        self.phase = Phase.IDLE
        self.started = 0
        self.recovered = 0
        self._yaw = 0.0
        self._turned = 0.0
        self._t0 = 0.0
        self._last_odo = -math.inf
        self._follower: PathFollower | None = None

    @property
    def active(self) -> bool:
        return self.phase is not Phase.IDLE

    def update(self, lost: bool, ok: bool, pose: Pose2, odometer_m: float, t: float) -> bool:
        """Advance on the tracking state; True when a recovery starts (the caller cancels its goal)."""
        if not self.enabled:
            return False
        if self.phase is Phase.IDLE:
            if lost and odometer_m - self._last_odo >= self.nav.recovery_grace_m:
                self.phase, self._yaw, self._turned, self._t0 = Phase.TURN, pose.yaw, 0.0, t
                self._last_odo = odometer_m
                self.started += 1
                return True
        elif ok:
            self.phase = Phase.IDLE
            self.recovered += 1
        return False

    def command(
        self,
        pose: Pose2,
        t: float,
        plan_to_keyframe: Callable[[], PathFollower | None],
    ) -> tuple[float, float]:
        """The recovery's velocity command; ``plan_to_keyframe`` gives a follower to the keyframe to go
        back to, or None when there is none."""
        v, w = 0.0, 0.0
        if self.phase is Phase.TURN:
            self._turned += abs(wrap_angle(pose.yaw - self._yaw))
            self._yaw = pose.yaw
            if self._turned < math.pi:
                return 0.0, self.nav.recovery_turn_rate_rps
            self._follower = plan_to_keyframe()
            self._t0 = t
            if self._follower is None:
                self.phase = Phase.IDLE  # nothing to go back to: explore on, on odometry
                return v, w
            self.phase = Phase.GOTO
        if self.phase is Phase.GOTO:
            assert self._follower is not None
            if self._follower.reached(pose) or t - self._t0 > self.nav.recovery_timeout_s:
                self.phase = Phase.IDLE
                return 0.0, 0.0
            return self._follower.command(pose)
        return v, w


def strongest_keyframe(
    poses: np.ndarray, landmark_counts: list[int] | np.ndarray, pose: Pose2, radius_m: float
) -> tuple[float, float] | None:
    """The keyframe within ``radius_m`` of ``pose`` that observed the most landmarks (x, y), or None."""
    if len(poses) == 0:
        return None
    near = np.nonzero(np.hypot(poses[:, 0] - pose.x, poses[:, 1] - pose.y) <= radius_m)[0]
    if len(near) == 0:
        return None
    counts = np.asarray(landmark_counts)[near]
    best = int(near[int(np.argmax(counts))])
    return float(poses[best, 0]), float(poses[best, 1])
