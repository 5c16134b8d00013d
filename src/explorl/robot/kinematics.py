"""Differential-drive (unicycle) base with speed and acceleration limits and collision checking.

Commands are (v [m/s], w [rad/s]); each step first rate-limits the command by the acceleration limits,
clips it to the speed limits, then integrates the unicycle exactly over ``dt`` (an arc). The footprint
is a disc: a step that would bring the disc into contact with a solid cell of the ground truth is not
taken (the robot stops, ``collided`` is set).

A robot on a :class:`~explorl.world.world.World` takes its step in one compiled call (:func:`_drive`,
with the collision test of :func:`~explorl.world.footprint.disc_clear`): the same operations in the same
order as the Python step below, so the same bits, at ~2 us instead of ~5-10 us a step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba as nb
import numpy as np

from explorl.core.config import RobotConfig
from explorl.core.types import Pose2
from explorl.world.footprint import disc_clear

if TYPE_CHECKING:
    from explorl.world.world import World


def integrate_unicycle(pose: Pose2, v: float, w: float, dt: float) -> Pose2:
    """Exact unicycle motion over ``dt`` at constant (v, w) (an arc; a straight line when the turn is
    under 1e-6 rad, where r = v / w would cancel catastrophically)."""
    return Pose2(*_arc(pose.x, pose.y, pose.yaw, v, w, dt))


@nb.njit(cache=True, nogil=True, inline="always")
def _pmin(a: float, b: float) -> float:
    """Python's ``min(a, b)`` (the first of equal values: the sign of a zero is kept)."""
    return b if b < a else a


@nb.njit(cache=True, nogil=True, inline="always")
def _pmax(a: float, b: float) -> float:
    """Python's ``max(a, b)``."""
    return b if b > a else a


@nb.njit(cache=True, nogil=True, inline="always")
def _arc(x: float, y: float, yaw: float, v: float, w: float, dt: float) -> tuple[float, float, float]:
    """:func:`integrate_unicycle` of the pose (x, y, yaw)."""
    two_pi = 2.0 * math.pi
    if abs(w * dt) < 1e-6:
        mid = yaw + 0.5 * w * dt
        return (
            x + v * dt * math.cos(mid),
            y + v * dt * math.sin(mid),
            (yaw + w * dt + math.pi) % two_pi - math.pi,
        )
    r = v / w
    yaw1 = yaw + w * dt
    return (
        x + r * (math.sin(yaw1) - math.sin(yaw)),
        y - r * (math.cos(yaw1) - math.cos(yaw)),
        (yaw1 + math.pi) % two_pi - math.pi,
    )


@nb.njit(cache=True, nogil=True, inline="always")
def _limits(
    v0: float, w0: float, v_cmd: float, w_cmd: float, dt: float, lim: np.ndarray
) -> tuple[float, float]:
    """The command (v_cmd, w_cmd) clipped to the speed limits, then reached from (v0, w0) within the
    acceleration limits over ``dt``. ``lim`` = (least v, most v, most |w|, linear and angular
    acceleration)."""
    v_target = _pmin(_pmax(v_cmd, lim[0]), lim[1])
    w_target = _pmin(_pmax(w_cmd, -lim[2]), lim[2])
    dv, dw = lim[3] * dt, lim[4] * dt
    return v0 + _pmax(-dv, _pmin(dv, v_target - v0)), w0 + _pmax(-dw, _pmin(dw, w_target - w0))


@nb.njit(cache=True, nogil=True)
def _drive(
    x: float, y: float, yaw: float, v0: float, w0: float, v_cmd: float, w_cmd: float, dt: float,
    lim: np.ndarray, solid: np.ndarray, geo: np.ndarray, radius: float, cap: float,
) -> tuple[float, float, float, float, float, bool]:  # fmt: skip
    """:meth:`DiffDriveRobot.step` from pose (x, y, yaw) at speeds (v0, w0): the new pose, speeds and
    whether it collided (``lim`` as :func:`_limits` takes it)."""
    v, w = _limits(v0, w0, v_cmd, w_cmd, dt, lim)
    nx, ny, nyaw = _arc(x, y, yaw, v, w, dt)
    if v != 0.0:
        free = disc_clear(solid, geo, nx, ny, radius, cap)
        if free:
            mx, my, _ = _arc(x, y, yaw, v, w, dt / 2)
            free = disc_clear(solid, geo, mx, my, radius, cap)
        if not free:
            tx, ty, tyaw = _arc(x, y, yaw, 0.0, w, dt)
            return tx, ty, tyaw, 0.0, w, True
    return nx, ny, nyaw, v, w, False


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

    def __init__(
        self,
        config: RobotConfig,
        clearance_at: Callable[[float, float], float],
        start: Pose2,
        world: World | None = None,
    ):
        self.config = config
        self.clearance_at = clearance_at
        self.state = RobotState(pose=start)
        c = config
        self._lim = np.array([
            -c.max_linear_speed_mps if c.allow_reverse else 0.0, c.max_linear_speed_mps,
            c.max_angular_speed_rps, c.max_linear_accel_mps2, c.max_angular_accel_rps2,
        ])  # fmt: skip
        """the limits as :func:`_limits` takes them"""
        self._compiled: tuple[np.ndarray, np.ndarray, float] | None = None
        """with ``world`` (whose ``clearance_at`` is the one given): the truth, its frame and the
        clearance cap, as :func:`_drive` takes them"""
        if world is not None:
            from explorl.world.frame_kernels import geometry
            from explorl.world.world import CLEARANCE_CAP_M

            # the compiled test is World.clearance_at's below its cap; a world without a solid cell
            # reads its whole-map transform there (World.clearance_at), so it keeps the Python step
            if config.radius_m <= CLEARANCE_CAP_M and world.has_solid:
                self._compiled = (world.solid, geometry(world.truth), CLEARANCE_CAP_M)

    @property
    def pose(self) -> Pose2:
        return self.state.pose

    def limit_command(self, v_cmd: float, w_cmd: float, dt: float) -> tuple[float, float]:
        """(v, w) of this step: the command within the speed and acceleration limits."""
        return _limits(self.state.v, self.state.w, v_cmd, w_cmd, dt, self._lim)

    def is_free(self, pose: Pose2) -> bool:
        """Whether the footprint at ``pose`` touches no solid cell."""
        return self.clearance_at(pose.x, pose.y) >= self.config.radius_m

    def step(self, v_cmd: float, w_cmd: float, dt: float) -> RobotState:
        if self._compiled is not None:
            solid, geo, cap = self._compiled
            st, p = self.state, self.state.pose
            r, lim = self.config.radius_m, self._lim
            x, y, yaw, v, w, hit = _drive(
                p.x, p.y, p.yaw, st.v, st.w, v_cmd, w_cmd, dt, lim, solid, geo, r, cap
            )
            if not hit:
                st.odometer_m += abs(v) * dt
            st.pose, st.v, st.w, st.collided = Pose2(x, y, yaw), v, w, hit
            return st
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
