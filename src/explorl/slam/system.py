"""The SLAM system: keyframes, tracking state, factor-graph back end, covisibility graph, occupancy map.

Call :meth:`Slam.step` once per simulation step with the odometry reading and a sensor feed; the
system decides itself when it needs a landmark observation or a depth scan (so perfect-localisation
mode does not pay for per-step camera processing). Everything it estimates lives in the *map frame*,
the robot's start pose, as in the original.

Between keyframes the estimate is the last keyframe's optimised pose composed with the odometry since
then. Data association is the landmark id the camera reports (the ORB matching of the original is not
modelled; see ``docs/slam.md``).
"""

from __future__ import annotations

import math
import time

import numpy as np

from explorl.core.config import LandmarkCameraConfig, OdometryNoiseConfig, SlamConfig
from explorl.core.errors import ConfigError
from explorl.core.types import Pose2, wrap_angle
from explorl.robot.odometry import motion_covariance, motion_covariances
from explorl.sensors.camera import LandmarkObservation
from explorl.slam.covisibility import CovisibilityGraph, Edge, EdgeRecorder
from explorl.slam.keyframe_scans import KeyframeScans
from explorl.slam.occupancy import OccupancyGrid
from explorl.slam.state import Growing, SensorFeed, SlamEvent, TrackingState

__all__ = ["SensorFeed", "Slam", "SlamEvent", "TrackingState"]
from explorl.slam.tracking import gated_refinement
from explorl.world.gridmap import GridMap


class Slam:
    """Keyframe landmark SLAM with iSAM2 (or perfect localisation) and log-odds occupancy mapping."""

    def __init__(
        self,
        map_bounds: tuple[float, float, float, float],
        config: SlamConfig | None = None,
        *,
        odometry_noise: OdometryNoiseConfig | None = None,
        camera: LandmarkCameraConfig | None = None,
    ):
        self.config = config or SlamConfig()
        self.odometry_noise = odometry_noise or OdometryNoiseConfig()
        self.camera = camera or LandmarkCameraConfig()
        self.occupancy = OccupancyGrid(map_bounds, self.config.occupancy)
        self.backend = None
        if not self.config.perfect:
            from explorl.slam.backend import GtsamBackend

            c = self.config
            self.backend = GtsamBackend(
                bearing_sigma_rad=self.camera.bearing_noise_rad,
                range_sigma_m=self.camera.range_noise_m,
                range_sigma_per_m=self.camera.range_noise_per_m,
                robust_kernel=c.robust_kernel,
                robust_k=c.robust_k,
                relinearize_threshold=c.relinearize_threshold,
                relinearize_skip=c.relinearize_skip,
            )
        self.state = TrackingState.NOT_INITIALISED
        self.pose = Pose2(0.0, 0.0, 0.0)
        """current estimate (map frame)"""
        self.events: list[SlamEvent] = []
        cam = self.camera
        self._graph = EdgeRecorder(
            self.config.covisibility_min_shared,
            cam.bearing_noise_rad,
            cam.range_noise_m,
            cam.range_noise_per_m,
        )
        """the pose graph's edges, recorded at each keyframe and computed on request"""
        # keyframes
        self._kf_est = Growing((3,))
        self._kf_last: Pose2 | None = None
        """the newest keyframe's estimate as a pose (``_kf_est``'s last row; set where that row changes)"""
        self._kf_t: list[float] = []
        self._kf_odom: list[Pose2] = []
        self._kf_ids: list[np.ndarray] = []
        self._kf_truth: list[Pose2 | None] = []
        # landmarks (indexed by the camera's landmark id)
        self._mapped = np.zeros(256, dtype=bool)
        self._lm_xy = np.zeros((256, 2))
        self._in_last_kf = np.zeros(256, dtype=bool)
        """mapped landmarks the last keyframe detected (for the tracked-ratio keyframe rule)"""
        self._n_in_last_kf = 0
        # odometry bookkeeping
        self._odom0: Pose2 | None = None
        self._truth0: Pose2 | None = None
        self._last_odom: Pose2 | None = None
        self._path_since_kf = 0.0
        self._turn_since_kf = 0.0
        self._last_scan_t = -math.inf
        self._force_kf = False
        self._refreshed_at = 0
        self._last_track_t = -math.inf
        self._weak_since = math.inf
        self.matched = 0
        """mapped landmarks detected at the last step"""
        self.scans = KeyframeScans()
        """the depth scans the map is rebuilt from"""
        # timing
        self.step_seconds = 0.0
        self.step_split = {"camera": 0.0, "isam2": 0.0, "read-backs": 0.0, "rebuilds": 0.0}
        """of ``step_seconds``: the landmark camera's detections, iSAM2 updates, read-backs of the whole
        solution and map rebuilds done inside :meth:`step` (those a public view triggers are not)"""
        self._rebuild_total_s = 0.0
        self.covisibility_seconds = 0.0
        self.mapping_seconds = 0.0
        self.rebuild_seconds: list[float] = []
        self.n_steps = 0
        self.loop_closures = 0
        self.refinements_rejected = 0

    # -- public views --------------------------------------------------------------------------------
    @property
    def n_keyframes(self) -> int:
        return self._kf_est.n

    @property
    def keyframe_estimates(self) -> np.ndarray:
        """[K, 3] keyframe estimates as of the last read-back (no refresh; a view, do not modify)."""
        return self._kf_est.view

    def keyframe_poses(self) -> np.ndarray:
        """[K, 3] keyframe estimates (map frame)."""
        self.refresh()
        return self._kf_est.view.copy()

    def keyframe_times(self) -> np.ndarray:
        return np.array(self._kf_t)

    def keyframe_odometry(self) -> np.ndarray:
        """[K, 3] odometry readings at the keyframes, as given to :meth:`step`."""
        return np.array([p.as_array() for p in self._kf_odom]).reshape(-1, 3)

    def keyframe_truth(self) -> np.ndarray | None:
        """[K, 3] ground-truth poses at the keyframes (evaluation only; None if not supplied)."""
        if not self._kf_truth or any(p is None for p in self._kf_truth):
            return None
        return np.array([p.as_array() for p in self._kf_truth if p is not None])

    def keyframe_landmark_lists(self) -> list[np.ndarray]:
        """Landmark ids of every keyframe (read-only views; do not modify)."""
        return list(self._kf_ids)

    def keyframe_landmarks(self, k: int) -> np.ndarray:
        """Landmark ids keyframe ``k`` holds as measurements."""
        return self._kf_ids[k].copy()

    def landmark_estimates(self) -> tuple[np.ndarray, np.ndarray]:
        """(ids [M], xy [M, 2]) of every mapped landmark (map frame)."""
        self.refresh()
        ids = np.nonzero(self._mapped)[0]
        return ids, self._lm_xy[ids].copy()

    def graph(self, min_shared: int | None = None) -> CovisibilityGraph:
        """The covisibility pose graph; ``min_shared``: its covisibility threshold, if not the
        configured one (>= 2). A lower threshold adds the weaker pairs, each edge computed once, on the
        first request, from the poses and landmarks as they were when its newer keyframe was inserted
        (so it equals what the SLAM would have recorded with that threshold)."""
        edges = list(self.edges)
        if min_shared is not None:
            if min_shared < 2:
                raise ConfigError(f"covisibility threshold: must be >= 2 shared landmarks, got {min_shared}")
            if min_shared > self.config.covisibility_min_shared:
                edges = [e for e in edges if e.kind != "covisibility" or e.shared >= min_shared]
            else:
                edges += self._graph.weak_edges(min_shared)
        return CovisibilityGraph(self.keyframe_poses(), edges)

    @property
    def edges(self) -> list[Edge]:
        """The pose graph's edges in the order they were recorded (:class:`EdgeRecorder`): each
        keyframe's odometry edge, then its covisibility edges, computed on the first request."""
        return self._graph.edges

    def occupancy_map(self) -> GridMap:
        """The occupancy grid as ROS cell values (map frame)."""
        self.refresh()
        return self.occupancy.to_gridmap()

    def drain_events(self) -> list[SlamEvent]:
        ev, self.events = self.events, []
        return ev

    # -- the step --------------------------------------------------------------------------------------
    def start(self, odom: Pose2, truth: Pose2 | None = None) -> None:
        """Fix the map frame: the odometry (and, for perfect mode, the true) pose before the first step.

        Without this call the first :meth:`step`'s readings define the map frame.
        """
        if self.n_steps:
            raise RuntimeError("Slam.start must come before the first step")
        self._odom0 = self._last_odom = odom
        self._truth0 = truth

    def step(self, t: float, odom: Pose2, feed: SensorFeed, truth: Pose2 | None = None) -> bool:
        """Process one step; returns True when a keyframe was created.

        ``truth`` (world frame) is used only in perfect mode and, when given, stored at keyframes for
        evaluation.
        """
        t0 = time.perf_counter()
        b = self.backend
        u0, e0 = (b.update_total_s, b.estimate_total_s) if b is not None else (0.0, 0.0)
        r0 = self._rebuild_total_s
        try:
            return self._step(t, odom, feed, truth)
        finally:
            self.step_seconds += time.perf_counter() - t0
            self.n_steps += 1
            split = self.step_split
            if b is not None:
                split["isam2"] += b.update_total_s - u0
                split["read-backs"] += b.estimate_total_s - e0
            split["rebuilds"] += self._rebuild_total_s - r0

    def _observe(self, feed: SensorFeed) -> LandmarkObservation:
        """The camera's detections, timed."""
        t0 = time.perf_counter()
        obs = feed.observe()
        self.step_split["camera"] += time.perf_counter() - t0
        return obs

    def _step(self, t: float, odom: Pose2, feed: SensorFeed, truth: Pose2 | None) -> bool:
        c = self.config
        if self._odom0 is None:
            self._odom0 = odom
        if self._truth0 is None:
            self._truth0 = truth
        if self._last_odom is not None:
            d = self._last_odom.between(odom)
            self._path_since_kf += math.hypot(d.x, d.y)
            self._turn_since_kf += abs(d.yaw)
        self._last_odom = odom

        if c.perfect:
            if truth is None or self._truth0 is None:
                raise ValueError("Slam(perfect=True).step needs the true pose")
            self.pose = self._truth0.between(truth)
            made = False
            if self.n_keyframes == 0 or self._motion_since_kf(self.pose) or self._force_kf:
                if t - (self._kf_t[-1] if self._kf_t else -math.inf) >= c.keyframe_min_interval_s:
                    self._make_keyframe(t, odom, self._observe(feed), self.pose, truth)
                    if self.state is TrackingState.NOT_INITIALISED:
                        self.state = TrackingState.OK
                        self.events.append(SlamEvent(t, "initialised", 0))
                    made = True
            self._maybe_scan(t, feed, made)
            return made

        if (
            self.state is not TrackingState.NOT_INITIALISED
            and t - self._last_track_t < c.tracking_interval_s - 1e-9
        ):
            # between tracked frames: odometry prediction only
            last = self.n_keyframes - 1
            assert self._kf_last is not None
            self.pose = self._kf_last.compose(self._kf_odom[last].between(odom))
            self._maybe_scan(t, feed, False)
            return False
        self._last_track_t = t
        obs = self._observe(feed)
        if self.state is TrackingState.NOT_INITIALISED:
            self.pose = self._odom0.between(odom)
            if len(obs) >= c.init_min_landmarks:
                self._make_keyframe(t, odom, obs, self.pose, truth)
                self.state = TrackingState.OK
                self.events.append(SlamEvent(t, "initialised", 0, float(len(obs))))
                self._maybe_scan(t, feed, True)
                return True
            return False

        last = self.n_keyframes - 1
        assert self._kf_last is not None
        self.pose = self._kf_last.compose(self._kf_odom[last].between(odom))
        ids = obs.ids
        self._grow(int(ids.max()) + 1 if len(ids) else 0)
        matched = int(np.count_nonzero(self._mapped[ids]))
        self.matched = matched
        if matched >= c.lost_below:
            self._weak_since = math.inf
        elif self._weak_since == math.inf:
            self._weak_since = t
        if self.state is TrackingState.OK and t - self._weak_since >= c.lost_after_s - 1e-9:
            self.state = TrackingState.LOST
            self.events.append(SlamEvent(t, "lost", last, float(matched)))
        elif self.state is TrackingState.LOST and matched >= c.relocalise_min:
            self.state = TrackingState.OK
            self.events.append(SlamEvent(t, "relocalised", last, float(matched)))
            self._force_kf = True

        made = False
        if self.state is TrackingState.OK and t - self._kf_t[-1] >= c.keyframe_min_interval_s:
            n_last = self._n_in_last_kf
            tracked = int(np.count_nonzero(self._in_last_kf[ids])) if n_last else 0
            weak = (n_last > 0 and tracked < c.keyframe_tracked_ratio * n_last) or (
                matched < c.keyframe_min_tracked
            )
            if self._force_kf or weak or self._motion_since_kf(self.pose):
                self._make_keyframe(t, odom, obs, self.pose, truth)
                made = True
        self._maybe_scan(t, feed, made)
        return made

    # -- internals -------------------------------------------------------------------------------------
    def _motion_since_kf(self, pose: Pose2) -> bool:
        if self.n_keyframes == 0:
            return True
        ref = self._kf_last
        assert ref is not None
        c = self.config
        return (
            ref.distance_to(pose) >= c.keyframe_distance_m
            or abs(wrap_angle(pose.yaw - ref.yaw)) >= c.keyframe_angle_rad
        )

    def _grow(self, n: int) -> None:
        if n <= len(self._mapped):
            return
        size = max(n, 2 * len(self._mapped))
        for name in ("_mapped", "_in_last_kf"):
            old = getattr(self, name)
            new = np.zeros(size, dtype=bool)
            new[: len(old)] = old
            setattr(self, name, new)
        xy = np.zeros((size, 2))
        xy[: len(self._lm_xy)] = self._lm_xy
        self._lm_xy = xy

    def _select(self, obs: LandmarkObservation) -> np.ndarray:
        """Indices into ``obs`` used as factors: the ``max_observations`` nearest landmarks.

        Near landmarks are measured best and leave the view soonest, so each one links only a few
        consecutive keyframes; that keeps iSAM2's updates local (far, long-lived landmarks tie many
        keyframes together and made each update several times slower).
        """
        n = len(obs)
        cap = self.config.max_observations
        if n <= cap:
            return np.arange(n)
        return np.sort(np.argsort(obs.ranges, kind="stable")[:cap])

    def _make_keyframe(
        self, t: float, odom: Pose2, obs: LandmarkObservation, guess: Pose2, truth: Pose2 | None
    ) -> None:
        c = self.config
        k = self.n_keyframes
        self._grow(int(obs.ids.max()) + 1 if len(obs) else 0)
        sel = self._select(obs)
        ids, ranges, bearings = obs.ids[sel], obs.ranges[sel], obs.bearings[sel]
        is_new = ~self._mapped[ids]
        known = self._mapped[obs.ids]
        rel = gate = factor = None
        path, turn = self._path_since_kf, self._turn_since_kf
        if self.backend is not None and k > 0:  # the refinement's gate (no floor) and the factor's
            rel = self._kf_odom[-1].between(odom)  # covariance of the odometry reading's motion
            floors = ((0.0, 0.0, 0.0), c.odometry_sigma_floor)
            gate, factor = motion_covariances(rel, path, turn, self.odometry_noise, floors)
        if gate is not None and np.count_nonzero(known) >= c.refine_min_landmarks:
            guess = self._refined(guess, gate, obs, known)
        a = guess.yaw + bearings
        new_xy = np.column_stack([guess.x + ranges * np.cos(a), guess.y + ranges * np.sin(a)])[is_new]
        new_ids = ids[is_new]
        odometry = None
        if k > 0:
            # the link to the previous keyframe: the odometry reading's motion (SLAM), or the true motion
            # between the two keyframe poses (perfect mode)
            if rel is None or factor is None:
                rel = Pose2.from_array(self._kf_est.view[-1]).between(guess)
                factor = motion_covariance(rel, path, turn, self.odometry_noise, c.odometry_sigma_floor)
            odometry = (rel.as_array(), factor)
            self._graph.add_odometry(k - 1, k, factor)
        if self.backend is not None:
            self.backend.add_keyframe(
                guess.as_array(),
                odometry=odometry,
                ids=ids,
                ranges=ranges,
                bearings=bearings,
                new_ids=new_ids,
                new_xy=new_xy,
            )
        self._mapped[new_ids] = True
        self._lm_xy[new_ids] = new_xy
        self._kf_est.append(guess.as_array())
        if self.backend is not None and (k + 1) % c.optimise_every == 0:
            self.backend.optimise()

        self._kf_t.append(t)
        self._kf_odom.append(odom)
        self._kf_ids.append(ids.copy())
        self._kf_truth.append(truth)
        self._in_last_kf[:] = False
        self._in_last_kf[obs.ids[self._mapped[obs.ids]]] = True
        self._n_in_last_kf = int(np.count_nonzero(self._in_last_kf))
        self._path_since_kf = 0.0
        self._turn_since_kf = 0.0
        self._force_kf = False
        self.pose = self._kf_last = Pose2.from_array(self._kf_est.view[k])

        t_cov = time.perf_counter()
        self._add_covisibility_edges(k, ids)
        self.covisibility_seconds += time.perf_counter() - t_cov

        if self.backend is not None and (k + 1) % c.full_estimate_every == 0:
            self.refresh(t)

    def refresh(self, t: float | None = None) -> None:
        """Read the whole solution back from the back end; detect loop closures and rebuild the map.

        A loop closure is an update that moved a keyframe at least ``loop_min_age`` keyframes old by more
        than ``loop_shift_m`` since the previous read-back. Called every ``full_estimate_every``
        keyframes and by the public views, so what they return is never stale.
        """
        if self.backend is None or self._refreshed_at == self.n_keyframes:
            return
        c = self.config
        prev = self._kf_est.view.copy()
        poses, points = self.backend.estimate()
        self._kf_est.replace(poses)
        self._kf_last = Pose2.from_array(poses[-1])
        self._lm_xy[np.nonzero(self._mapped)[0]] = points
        self._refreshed_at = k = self.n_keyframes
        old = k - c.loop_min_age
        if old > 0:
            shift = float(np.max(np.hypot(*(poses[:old] - prev[:old])[:, :2].T)))
            if shift > c.loop_shift_m:
                self.loop_closures += 1
                self.events.append(
                    SlamEvent(self._kf_t[-1] if t is None else t, "loop_closure", k - 1, shift)
                )
                self.rebuild_map()
        assert self._last_odom is not None
        self.pose = self._kf_last.compose(self._kf_odom[-1].between(self._last_odom))

    def _refined(self, guess: Pose2, gate: np.ndarray, obs: LandmarkObservation, known: np.ndarray) -> Pose2:
        """Motion-only refinement of the odometry prediction, accepted only if it fits and is plausible.

        Rejected when the whitened residuals stay large (a wrong local minimum) or when the correction
        is implausible under the odometry covariance since the last keyframe (``gate``, without a
        floor; chi-square gate, 3 dof, 99.9 %); a rejected refinement leaves the prediction, which the
        factor graph then corrects.
        """
        c, cam = self.config, self.camera
        cov = gate + np.diag(np.square(c.refine_gate_slack))
        sigmas = (cam.bearing_noise_rad, cam.range_noise_m, cam.range_noise_per_m)
        lms, ranges, bearings = self._lm_xy[obs.ids[known]], obs.ranges[known], obs.bearings[known]
        refined = gated_refinement(
            guess.as_array(), lms, ranges, bearings, sigmas, c.robust_k, c.refine_max_rms, cov
        )
        if refined is None:
            self.refinements_rejected += 1
            return guess
        return Pose2.from_array(refined)

    def _add_covisibility_edges(self, k: int, ids: np.ndarray) -> None:
        self._graph.add_keyframe(k, ids, self._kf_est.view, self._lm_xy)

    def _maybe_scan(self, t: float, feed: SensorFeed, keyframe: bool) -> None:
        if self.n_keyframes == 0:
            return
        if not keyframe and t - self._last_scan_t < self.config.occupancy.interval_s - 1e-9:
            return
        t0 = time.perf_counter()
        assert self._kf_last is not None
        rel = self._kf_last.between(self.pose).as_array()
        self.scans.add(self.occupancy, self.n_keyframes - 1, rel, self.pose.as_array(), feed.depth_scan())
        self._last_scan_t = t
        self.mapping_seconds += time.perf_counter() - t0

    def scan_poses(self) -> np.ndarray:
        """[S, 3] current estimates of the poses of all stored scans (map frame)."""
        return self.scans.poses(self._kf_est.view)

    def rebuild_map(self, whole: bool = False) -> float:
        """The map of every stored scan within ``OccupancyConfig.rebuild_tolerance_m`` of its current
        estimate (exactly at it, and the whole map re-integrated, with ``whole``; else only the part
        the moved scans meet, :meth:`OccupancyGrid.rebuild`); returns the time [s]."""
        t0 = time.perf_counter()
        tol = self.config.occupancy.rebuild_tolerance_m
        if not self.scans.rebuild(self.occupancy, self._kf_est.view, whole, tol):
            return 0.0
        dt = time.perf_counter() - t0
        self.rebuild_seconds.append(dt)
        self._rebuild_total_s += dt
        return dt

    @property
    def n_scans(self) -> int:
        return len(self.scans)

    @property
    def optimisation_seconds(self) -> list[float]:
        return [] if self.backend is None else list(self.backend.update_seconds)
