"""Wheel odometry with per-motion noise (the odometry motion model of Thrun et al., ch. 5.4).

Each true motion increment is decomposed into (rot1, trans, rot2); each part is perturbed with a
Gaussian whose *variance* grows linearly with the rotation and translation of that motion (so the drift
over a path does not depend on the simulation step), and the noisy increment is composed onto the
odometry pose. Odometry therefore drifts without bound, as real wheel
odometry does; ``perfect=True`` reproduces the true motion.
"""

from __future__ import annotations

import math

import numpy as np

from explorl.core.config import OdometryNoiseConfig
from explorl.core.types import Pose2, wrap_angle


def decompose_motion(a: Pose2, b: Pose2) -> tuple[float, float, float]:
    """(rot1, trans, rot2) taking pose ``a`` to pose ``b``."""
    dx, dy = b.x - a.x, b.y - a.y
    trans = math.hypot(dx, dy)
    rot1 = wrap_angle(math.atan2(dy, dx) - a.yaw) if trans > 1e-9 else 0.0
    # driving backwards: express as a backward translation rather than two half-turns
    if abs(rot1) > math.pi / 2:
        rot1 = wrap_angle(rot1 - math.pi)
        trans = -trans
    rot2 = wrap_angle(b.yaw - a.yaw - rot1)
    return rot1, trans, rot2


def compose_motion(a: Pose2, rot1: float, trans: float, rot2: float) -> Pose2:
    yaw = a.yaw + rot1
    return Pose2(a.x + trans * math.cos(yaw), a.y + trans * math.sin(yaw), wrap_angle(yaw + rot2))


class Odometry:
    """Accumulates noisy odometry from true pose increments; starts at the true start pose."""

    def __init__(self, config: OdometryNoiseConfig, start: Pose2, rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self.pose = start
        self._last_true = start

    def sample_increment(self, rot1: float, trans: float, rot2: float) -> tuple[float, float, float]:
        c = self.config
        if c.perfect:
            return rot1, trans, rot2
        at = abs(trans)
        s_rot1 = math.sqrt(c.rot_per_rot**2 * abs(rot1) + c.rot_per_trans**2 * at / 2)
        s_trans = math.sqrt(c.trans_per_trans**2 * at + c.trans_per_rot**2 * (abs(rot1) + abs(rot2)))
        s_rot2 = math.sqrt(c.rot_per_rot**2 * abs(rot2) + c.rot_per_trans**2 * at / 2)
        # Python floats, not numpy scalars: the same draws and the same IEEE operations (so the same
        # bits), but the odometry pose, and the SLAM pose composed from it, would otherwise carry
        # numpy.float64 into every pose operation of the step, each ~3x slower on numpy scalars
        n0, n1, n2 = self.rng.standard_normal(3).tolist()
        return rot1 + s_rot1 * n0, trans + s_trans * n1, rot2 + s_rot2 * n2

    def update(self, true_pose: Pose2) -> Pose2:
        """Advance with the true motion since the last call; returns the odometry pose."""
        rot1, trans, rot2 = decompose_motion(self._last_true, true_pose)
        self._last_true = true_pose
        if trans == 0.0 and rot1 == 0.0 and rot2 == 0.0:
            return self.pose
        self.pose = compose_motion(self.pose, *self.sample_increment(rot1, trans, rot2))
        return self.pose


def motion_covariance(
    delta: Pose2,
    path_m: float,
    turn_rad: float,
    config: OdometryNoiseConfig,
    floor: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Approximate 3x3 covariance of an odometry displacement ``delta`` (in the start pose's frame).

    ``path_m`` and ``turn_rad`` are the distance driven and the total absolute rotation that produced
    ``delta``. The heading variance and the along-track variance follow the same linear model as
    :meth:`Odometry.sample_increment`; a heading error that grows linearly over the path gives the
    cross-track variance ``var_yaw * d^2 / 3`` and the cross-track/heading covariance ``var_yaw * d / 2``.
    The along/cross axes point along ``delta``'s translation. ``floor`` is added as a minimum std.
    """
    return motion_covariances(delta, path_m, turn_rad, config, (floor,))[0]


def motion_covariances(
    delta: Pose2,
    path_m: float,
    turn_rad: float,
    config: OdometryNoiseConfig,
    floors: tuple[tuple[float, float, float], ...],
) -> list[np.ndarray]:
    """:func:`motion_covariance` with each of ``floors``, the model computed once (the SLAM's
    refinement gate and odometry factor take the same motion with two floors)."""
    base = _turned_model(delta, path_m, turn_rad, config)
    out = []
    for floor in floors:
        cov = base.copy()
        cov += np.diag(np.square(np.asarray(floor, dtype=np.float64)))
        out.append(cov)
    return out


def _turned_model(delta: Pose2, path_m: float, turn_rad: float, config: OdometryNoiseConfig) -> np.ndarray:
    """The model's covariance turned to ``delta``'s heading, before any floor."""
    c = config
    if c.perfect:
        var_yaw = var_along = var_cross = cov_cross_yaw = 0.0
    else:
        var_yaw = c.rot_per_rot**2 * turn_rad + c.rot_per_trans**2 * path_m
        var_along = c.trans_per_trans**2 * path_m + c.trans_per_rot**2 * turn_rad
        var_cross = var_yaw * path_m**2 / 3.0
        cov_cross_yaw = var_yaw * path_m / 2.0
    heading = math.atan2(delta.y, delta.x) if math.hypot(delta.x, delta.y) > 1e-9 else 0.0
    ch, sh = math.cos(heading), math.sin(heading)
    rot = np.array([[ch, -sh, 0.0], [sh, ch, 0.0], [0.0, 0.0, 1.0]])
    local = np.array(
        [[var_along, 0.0, 0.0], [0.0, var_cross, cov_cross_yaw], [0.0, cov_cross_yaw, var_yaw]],
        dtype=np.float64,
    )
    return rot @ local @ rot.T
