"""Configuration dataclasses (frozen, typed; each field's docstring is its help text).

Defaults follow the original ExplORB-SLAM system (``docs/departures.md`` lists where we differ).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from explorl.core.errors import ConfigError


def _check_positive(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ConfigError(f"{type(obj).__name__}.{name}: must be a positive number, got {value!r}")


@dataclass(frozen=True)
class RobotConfig:
    """A Kobuki-like differential-drive base."""

    radius_m: float = 0.15
    """robot footprint radius [m]"""
    max_linear_speed_mps: float = 0.2
    """forward speed limit [m/s] (move_base/TEB of the original)"""
    max_angular_speed_rps: float = 0.5
    """turn rate limit [rad/s]"""
    max_linear_accel_mps2: float = 0.7
    """linear acceleration limit [m/s^2]"""
    max_angular_accel_rps2: float = 0.7
    """angular acceleration limit [rad/s^2]"""
    allow_reverse: bool = False
    """whether negative linear speed commands are honoured"""

    def __post_init__(self) -> None:
        _check_positive(
            self,
            "radius_m",
            "max_linear_speed_mps",
            "max_angular_speed_rps",
            "max_linear_accel_mps2",
            "max_angular_accel_rps2",
        )


@dataclass(frozen=True)
class OdometryNoiseConfig:
    """Per-motion odometry noise; variances grow linearly with the motion (random-walk drift).

    var_rot = rot_per_rot^2 * |d_rot| + rot_per_trans^2 * d_trans
    var_trans = trans_per_trans^2 * d_trans + trans_per_rot^2 * |d_rot|
    """

    rot_per_rot: float = 0.05
    """heading noise of turning: std after turning 1 rad [rad/sqrt(rad)]"""
    rot_per_trans: float = 0.02
    """heading noise of driving: std after driving 1 m [rad/sqrt(m)]"""
    trans_per_trans: float = 0.03
    """distance noise of driving: std after driving 1 m [m/sqrt(m)]"""
    trans_per_rot: float = 0.005
    """distance noise of turning: std after turning 1 rad [m/sqrt(rad)]"""
    perfect: bool = False
    """no noise at all (odometry equals ground truth motion)"""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name != "perfect" and (not math.isfinite(value) or value < 0):
                raise ConfigError(f"OdometryNoiseConfig.{f.name}: must be >= 0, got {value!r}")


@dataclass(frozen=True)
class DepthCameraConfig:
    """RGB-D camera used as a depth fan for mapping (720 px, HFOV 1.57 rad in the original)."""

    hfov_rad: float = math.pi / 2
    """horizontal field of view [rad]"""
    n_beams: int = 128
    """beams across the field of view (128 keeps 4 m rays < 0.05 m apart)"""
    max_range_m: float = 4.0
    """range used for mapping [m]"""
    range_noise_m: float = 0.01
    """range noise standard deviation [m]"""

    def __post_init__(self) -> None:
        _check_positive(self, "hfov_rad", "n_beams", "max_range_m")
        if self.range_noise_m < 0:
            raise ConfigError("DepthCameraConfig.range_noise_m: must be >= 0")


@dataclass(frozen=True)
class LidarConfig:
    """360° lidar; feeds the costmaps only, as in the original."""

    n_beams: int = 360
    """beams over 360° [-]"""
    max_range_m: float = 3.5
    """maximum range [m]"""
    range_noise_m: float = 0.01
    """range noise standard deviation [m]"""

    def __post_init__(self) -> None:
        _check_positive(self, "n_beams", "max_range_m")
        if self.range_noise_m < 0:
            raise ConfigError("LidarConfig.range_noise_m: must be >= 0")


@dataclass(frozen=True)
class LandmarkCameraConfig:
    """The visual front end: landmarks in the camera frustum with line of sight."""

    hfov_rad: float = math.pi / 2
    """horizontal field of view [rad]"""
    frustum_distance_m: float = 3.0
    """ORB-SLAM 'frustum culling' distance: visible if 0 < depth <= this [m]"""
    range_noise_m: float = 0.02
    """range noise standard deviation [m]"""
    range_noise_per_m: float = 0.01
    """extra range noise per metre of range [m/m]"""
    bearing_noise_rad: float = 0.01
    """bearing noise standard deviation [rad]"""
    detection_prob: float = 0.95
    """probability of detecting a visible landmark when not turning"""
    blur_onset_rps: float = 0.35
    """angular speed where motion blur starts to drop detections [rad/s]"""
    blur_full_rps: float = 0.8
    """angular speed where detection probability reaches zero [rad/s]"""

    def __post_init__(self) -> None:
        _check_positive(self, "hfov_rad", "frustum_distance_m")
        if not 0.0 <= self.detection_prob <= 1.0:
            raise ConfigError("LandmarkCameraConfig.detection_prob: must be within [0, 1]")
        if not 0.0 <= self.blur_onset_rps < self.blur_full_rps:
            raise ConfigError("LandmarkCameraConfig: need 0 <= blur_onset_rps < blur_full_rps")

    def detection_probability(self, angular_speed_rps: float) -> float:
        """Detection probability at a given turn rate (linear fall-off between onset and full blur)."""
        w = abs(angular_speed_rps)
        if w <= self.blur_onset_rps:
            return self.detection_prob
        frac = (self.blur_full_rps - w) / (self.blur_full_rps - self.blur_onset_rps)
        return self.detection_prob * max(0.0, frac)


@dataclass(frozen=True)
class SensorsConfig:
    depth: DepthCameraConfig = field(default_factory=DepthCameraConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    camera: LandmarkCameraConfig = field(default_factory=LandmarkCameraConfig)


@dataclass(frozen=True)
class SimConfig:
    """Simulation clock."""

    dt_s: float = 0.1
    """fixed simulation step [s]"""

    def __post_init__(self) -> None:
        _check_positive(self, "dt_s")


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """A JSON-ready dict of a config dataclass (saved with every run)."""
    return asdict(cfg)
