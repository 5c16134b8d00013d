"""The back end's read-back: iSAM2's estimate rebuilt from the kept linearisation point and the delta."""

from __future__ import annotations

import math

import numpy as np

from explorl.sim.slam_drive import run_slam_drive
from explorl.slam import backend
from explorl.world.registry import load_world


def test_the_compiled_retraction_is_gtsams_pose2_retract_bit_for_bit() -> None:
    """Random poses and tangents from 1e-12 to 1 (the straight-line branch below 1e-10 included)."""
    rng = np.random.default_rng(3)
    n = 4000
    lin, delta, ref = np.empty((n, 4)), np.empty((n, 3)), np.empty((n, 4))
    for i in range(n):
        p = backend.gtsam.Pose2(*(rng.normal(size=3) * 5))
        v = rng.normal(size=3) * 10 ** rng.uniform(-12, 0)
        if i % 10 == 0:
            v[2] = 0.0
        r = p.retract(v)
        lin[i] = (p.x(), p.y(), p.rotation().c(), p.rotation().s())
        delta[i] = v
        ref[i] = (r.x(), r.y(), r.rotation().c(), r.rotation().s())
    out = np.empty_like(lin)
    backend.retract_pose2(lin, delta, out)
    np.testing.assert_array_equal(out, ref)
    # a fresh pose's rotation is Rot2.fromAngle: the math module's cos and sin
    th = rng.normal(size=200) * 4
    rots = [backend.gtsam.Pose2(0.0, 0.0, float(t)).rotation() for t in th]
    assert [(r.c(), r.s()) for r in rots] == [(math.cos(t), math.sin(t)) for t in th]


def test_every_read_back_of_a_house_drive_is_calculate_estimates(monkeypatch) -> None:
    """600 s of the house route (loop closures, relinearisations): at every read-back the fast path
    gives the same bits as iSAM2's ``calculateEstimate`` for every keyframe and landmark."""
    seen = {"read_backs": 0, "relinearised": 0}
    fast = backend.GtsamBackend._read_back
    relinearise = backend.GtsamBackend._relinearise

    def checked(self):
        poses, points = fast(self)
        ref_poses, ref_points = self._calculate_estimate()
        np.testing.assert_array_equal(poses, ref_poses)
        np.testing.assert_array_equal(points, ref_points)
        seen["read_backs"] += 1
        return poses, points

    def counted(self, d_xy, d_pose):
        before = self._lin_pose.copy(), self._lin_xy.copy()
        relinearise(self, d_xy, d_pose)
        moved = np.any(self._lin_pose != before[0]) or np.any(self._lin_xy != before[1])
        seen["relinearised"] += int(moved)

    monkeypatch.setattr(backend.GtsamBackend, "_read_back", checked)
    monkeypatch.setattr(backend.GtsamBackend, "_relinearise", counted)
    _report, slam, _drive = run_slam_drive(load_world("aws_house"), duration_s=600.0, seed=0)
    assert slam.backend is not None and slam.backend._fast
    assert seen["read_backs"] >= 20
    assert seen["relinearised"] >= 5  # the kept linearisation point really moved


def test_a_read_back_that_disagrees_falls_back_to_calculate_estimate(caplog) -> None:
    """A corrupted linearisation point is caught by the read-back's own check: it warns, answers with
    ``calculateEstimate`` and stays on it."""
    _report, slam, _drive = run_slam_drive(load_world("aws_house"), duration_s=60.0, seed=0)
    be = slam.backend
    assert be is not None
    want = be._calculate_estimate()
    be._lin_pose[-1, 0] += 1e-9  # the newest keyframe's linearisation point, off by a nanometre
    with caplog.at_level("WARNING", logger="explorl.slam.backend"):
        got = be._read_back()
    assert not be._fast and "calculateEstimate" in caplog.text
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])


def test_merging_new_landmark_ids_is_a_stable_argsort_of_them_all() -> None:
    """The landmark rows in id order are kept by inserting each update's new ids where they fall,
    not by sorting every id again: the same permutation as a stable argsort, batch after batch."""
    rng = np.random.default_rng(11)
    pool = rng.permutation(5000).astype(np.int64)
    ids = np.zeros(0, dtype=np.int64)
    by_id, keys = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    at = 0
    for _ in range(120):
        new = pool[at : at + int(rng.integers(0, 40))]
        at += len(new)
        by_id, keys = backend.merge_sorted(by_id, keys, new, len(ids))
        ids = np.concatenate([ids, new])
        assert np.array_equal(by_id, np.argsort(ids, kind="stable"))
        assert np.array_equal(keys, ids[by_id])
    assert len(ids) > 1000
