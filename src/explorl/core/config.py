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
    detection_range_m: float = 6.0
    """landmarks are detected up to this depth [m] (the RGB-D camera's features reach well beyond the
    3 m culling distance ExplORB uses for its hallucinated visibility)"""
    frustum_distance_m: float = 3.0
    """ExplORB's 'frustum culling' distance: a map point counts as visible to a *hallucinated* keyframe
    if 0 < depth <= this [m] (used by the decision layer, not by detection)"""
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
        _check_positive(self, "hfov_rad", "detection_range_m", "frustum_distance_m")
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


@dataclass(frozen=True)
class OccupancyConfig:
    """Log-odds occupancy mapping from the depth fan (the map the frontiers are detected on)."""

    resolution_m: float = 0.10
    """map cell size [m] (0.10 m in the original)"""
    margin_m: float = 2.0
    """extra map extent around the world's bounding box [m]"""
    log_odds_hit: float = 0.85
    """log-odds added to the cell a beam ends in (p = 0.7)"""
    log_odds_miss: float = -0.41
    """log-odds added to each cell a beam passes through (p = 0.4)"""
    log_odds_min: float = -2.0
    """lower clamp of a cell's log-odds"""
    log_odds_max: float = 3.5
    """upper clamp of a cell's log-odds"""
    occupied_above: float = 0.5
    """a cell is occupied when its log-odds exceeds this"""
    free_below: float = -0.4
    """a cell is free when its log-odds is below this"""
    hit_offset_m: float = 0.02
    """the hit cell is looked up this far beyond the measured range (2 sigma of the depth noise), so noise
    does not put half the hits of a wall in the free cell in front of it"""
    hit_weight: float = 4.0
    """per scan, a cell counts as hit when hit_weight * hits >= passes of that scan's beams"""
    interval_s: float = 0.5
    """a depth scan is integrated at every keyframe and at least this often in between [s]"""
    rebuild_tolerance_m: float = 0.05
    """a rebuild after a loop closure leaves a stored scan where the map has it while every point of
    its beams lies within this of where the current estimate puts it (|dxy| + its farthest range x
    |dyaw|; the hit cell, looked up ``hit_offset_m`` past the range, moves by at most that x |dyaw|
    more, under 0.3 mm at 0.05 m): half a cell by default, so the map is within half a cell of the
    exact map of the current estimates; 0 re-integrates every scan that moved at all (the exact map)
    [m]"""

    def __post_init__(self) -> None:
        _check_positive(self, "resolution_m", "log_odds_hit", "log_odds_max", "interval_s")
        if not self.log_odds_miss < 0 or not self.log_odds_min < 0:
            raise ConfigError("OccupancyConfig: log_odds_miss and log_odds_min must be negative")
        if not self.free_below < self.occupied_above:
            raise ConfigError("OccupancyConfig: need free_below < occupied_above")
        if self.margin_m < 0 or self.hit_offset_m < 0:
            raise ConfigError("OccupancyConfig: margin_m and hit_offset_m must be >= 0")
        if not self.rebuild_tolerance_m >= 0:  # NaN too
            got = self.rebuild_tolerance_m
            raise ConfigError(f"OccupancyConfig.rebuild_tolerance_m: must be >= 0, got {got}")


@dataclass(frozen=True)
class SlamConfig:
    """Keyframe-based landmark SLAM (the role ORB-SLAM2 plays in ExplORB-SLAM)."""

    perfect: bool = False
    """perfect localisation: the estimate is the ground truth and no factor graph is built"""
    tracking_interval_s: float = 0.2
    """camera frames are tracked this often [s] (5 Hz; odometry predicts the pose in between)"""
    keyframe_distance_m: float = 0.5
    """a new keyframe after driving this far since the last one [m]"""
    keyframe_angle_rad: float = math.radians(30.0)
    """... or after turning this much [rad]"""
    keyframe_tracked_ratio: float = 0.5
    """... or when fewer than this fraction of the last keyframe's landmarks are still detected"""
    keyframe_min_tracked: int = 12
    """... or when fewer than this many mapped landmarks are detected (map new ones before tracking fails)"""
    keyframe_min_interval_s: float = 0.3
    """never two keyframes closer in time than this [s]"""
    max_observations: int = 15
    """bearing-range factors per keyframe, at most (spread over the image); the rest only count for
    tracking and covisibility"""
    refine_min_landmarks: int = 5
    """a keyframe's pose is refined against the map when it sees at least this many mapped landmarks"""
    refine_max_rms: float = 3.0
    """... and the refinement is kept only if its whitened residual RMS is below this"""
    refine_gate_slack: tuple[float, float, float] = (0.1, 0.1, 0.05)
    """std added to the odometry covariance when gating a refinement (x [m], y [m], yaw [rad])"""
    init_min_landmarks: int = 6
    """the map starts with the first frame that detects at least this many landmarks"""
    lost_below: int = 5
    """tracking is LOST when fewer mapped landmarks than this are detected ..."""
    lost_after_s: float = 0.5
    """... for this long without a break [s] (one bad frame is not a failure)"""
    relocalise_min: int = 6
    """... and OK again when at least this many mapped landmarks are detected"""
    covisibility_min_shared: int = 10
    """two keyframes are covisible when they observe at least this many common landmarks (50 map points
    in ORB-SLAM, whose frames hold ~1000 features; ours hold ~25 landmarks)"""
    robust_kernel: str = "huber"
    """robust kernel on bearing-range factors: huber | cauchy | none"""
    robust_k: float = 1.345
    """kernel width in whitened units"""
    relinearize_threshold: float = 0.05
    """iSAM2 relinearisation threshold"""
    relinearize_skip: int = 5
    """iSAM2 relinearises every this many updates"""
    optimise_every: int = 4
    """iSAM2 runs one update per this many keyframes (ORB-SLAM's local mapping also lags tracking)"""
    full_estimate_every: int = 12
    """the whole solution (all keyframes and landmarks) is read back every this many keyframes; loop
    closures are detected and the map rebuilt then (the newest keyframe is read at every update)"""
    loop_shift_m: float = 0.03
    """an optimisation that moves a keyframe older than ``loop_min_age`` by more than this is a loop
    closure [m]"""
    loop_min_age: int = 15
    """keyframes at least this many keyframes old count for loop-closure detection"""
    odometry_sigma_floor: tuple[float, float, float] = (0.005, 0.005, 0.002)
    """minimum std of an odometry factor (x [m], y [m], yaw [rad]), so perfect odometry stays finite"""
    occupancy: OccupancyConfig = field(default_factory=OccupancyConfig)

    def __post_init__(self) -> None:
        _check_positive(
            self, "keyframe_distance_m", "keyframe_angle_rad", "max_observations", "robust_k", "loop_shift_m"
        )
        if not 0.0 <= self.keyframe_tracked_ratio <= 1.0:
            raise ConfigError("SlamConfig.keyframe_tracked_ratio: must be within [0, 1]")
        if self.robust_kernel not in ("huber", "cauchy", "none"):
            raise ConfigError(
                f"SlamConfig.robust_kernel: must be huber, cauchy or none, got {self.robust_kernel!r}"
            )
        if not 0 <= self.lost_below <= self.relocalise_min:
            raise ConfigError("SlamConfig: need 0 <= lost_below <= relocalise_min")
        if self.covisibility_min_shared < 2:
            raise ConfigError("SlamConfig.covisibility_min_shared: must be >= 2")
        if self.tracking_interval_s < 0:
            raise ConfigError("SlamConfig.tracking_interval_s: must be >= 0")
        if self.lost_after_s < 0 or self.keyframe_min_tracked < 0:
            raise ConfigError("SlamConfig: lost_after_s and keyframe_min_tracked must be >= 0")
        if self.full_estimate_every % max(self.optimise_every, 1):
            raise ConfigError("SlamConfig.full_estimate_every: must be a multiple of optimise_every")
        if (
            self.relinearize_skip < 1
            or self.optimise_every < 1
            or self.full_estimate_every < 1
            or self.loop_min_age < 1
            or self.init_min_landmarks < 1
        ):
            raise ConfigError(
                "SlamConfig: relinearize_skip, full_estimate_every, loop_min_age and init_min_landmarks"
                " must be >= 1"
            )
        if len(self.odometry_sigma_floor) != 3 or min(self.odometry_sigma_floor) <= 0:
            raise ConfigError("SlamConfig.odometry_sigma_floor: must be three positive numbers")


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """A JSON-ready dict of a config dataclass (saved with every run)."""
    return asdict(cfg)
