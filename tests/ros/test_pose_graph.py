"""ExplORB's pose graph over ROS (no ROS needed): the message round trip is exact, and explorb's
decisions on the decoded graph equal its decisions on the SLAM's own graph (issue 15, item 7)."""

from __future__ import annotations

import numpy as np
import pytest

from explorl.core.types import Pose2
from explorl.cycle.registry import make_selector
from explorl.decision import DecisionContext
from explorl.ros.convert import BadMessage
from explorl.ros.explorer import ExploreParams, Explorer
from explorl.ros.pose_graph import decode, encode
from explorl.sim.slam_drive import run_slam_drive
from explorl.world.registry import load_world


@pytest.fixture(scope="module")
def slam():  # type: ignore[no-untyped-def]
    _, s, _ = run_slam_drive(load_world("aws_house"), duration_s=150.0, seed=2)
    return s


def _message(slam, min_shared: int = 2):  # type: ignore[no-untyped-def]
    ids, xy = slam.landmark_estimates()
    return encode(slam.graph(min_shared), slam.keyframe_landmark_lists(), ids, xy)


def _key(e):  # type: ignore[no-untyped-def]
    return (e.i, e.j, e.kind, e.shared, e.weight, tuple(np.asarray(e.information).ravel()))


def test_the_round_trip_is_exact_and_the_reader_keeps_its_threshold(slam) -> None:  # type: ignore[no-untyped-def]
    dims, data = _message(slam)
    got = decode(dims, data.tolist())  # as rospy hands it over: a list of floats
    np.testing.assert_array_equal(got.graph.poses, slam.graph().poses)
    assert [_key(e) for e in got.graph.edges] == [_key(e) for e in slam.graph(2).edges]
    assert [_key(e) for e in got.at_threshold(None).edges] == [_key(e) for e in slam.graph().edges]
    assert [_key(e) for e in got.at_threshold(3).edges] == [_key(e) for e in slam.graph(3).edges]
    ids, xy = slam.landmark_estimates()
    np.testing.assert_array_equal(got.landmark_ids, ids)
    np.testing.assert_array_equal(got.landmark_xy, xy)
    for k, lms in enumerate(slam.keyframe_landmark_lists()):
        assert sorted(got.keyframe_landmarks[k].tolist()) == sorted(lms.tolist())


class _Recording:
    """A selector that remembers the Choice it made (the ROS path keeps only the index)."""

    def __init__(self, name: str):
        self.inner = make_selector(name)
        self.name, self.clustering, self.needs_graph = self.inner.name, self.inner.clustering, True
        self.graph_min_shared = getattr(self.inner, "graph_min_shared", None)
        self.choice = None

    def select(self, ctx):  # type: ignore[no-untyped-def]
        self.choice = self.inner.select(ctx)
        return self.choice


@pytest.mark.parametrize("name", ["explorb", "explorb_paper", "explorb_original"])
def test_explorb_over_ros_decides_as_on_the_slams_own_graph(slam, name: str) -> None:  # type: ignore[no-untyped-def]
    grid, pose = slam.occupancy_map(), slam.pose
    rec = _Recording(name)
    explorer = Explorer(ExploreParams(selector=name), selector=rec)  # type: ignore[arg-type]
    explorer.set_graph(*_message(slam))
    decision = explorer.decide(grid, pose, 150.0)
    assert decision is not None and explorer.graph_decisions == 1
    ros_choice = rec.choice
    assert ros_choice is not None and ros_choice.scores is not None
    # the same candidates, the SLAM's graph at the selector's threshold, straight into the selector
    direct = make_selector(name)
    cset, _ = Explorer(ExploreParams(selector=name)).policy.candidates(grid, pose, None)
    assert len(cset.candidates) == len(ros_choice.scores) >= 2
    ctx = DecisionContext(
        150.0, pose, cset.candidates, grid, slam.graph(getattr(direct, "graph_min_shared", None))
    )
    ctx.keyframe_landmarks = slam.keyframe_landmark_lists()
    ctx.landmark_ids, ctx.landmark_xy = slam.landmark_estimates()
    want = direct.select(ctx)
    assert ros_choice.index == want.index
    assert ros_choice.scores == pytest.approx(want.scores, rel=1e-12)
    # without the graph the ROS node's explorb is the nearest-candidate fallback, and says so by count
    bare = Explorer(ExploreParams(selector=name))
    bare.decide(grid, pose, 150.0)
    assert bare.graph_decisions == 0


def test_malformed_pose_graphs_are_one_line_errors(slam) -> None:  # type: ignore[no-untyped-def]
    dims, data = _message(slam)
    bad_cases = [
        ([("keyframes", 1, 3)], data, "layout"),
        (dims, data[:-1], "numbers for blocks"),
        (dims, np.where(np.arange(len(data)) == 5, np.nan, data), "not finite"),
    ]
    edges_at = dims[0][1] * 3
    wrong_edge = data.copy()
    wrong_edge[edges_at] = dims[0][1] + 5  # i beyond the keyframes
    bad_cases.append((dims, wrong_edge, "edge"))
    obs_at = len(data) - 2
    wrong_obs = data.copy()
    wrong_obs[obs_at] = -1
    bad_cases.append((dims, wrong_obs, "observation names a keyframe"))
    lm_at = edges_at + dims[1][1] * 14
    dup = data.copy()
    dup[lm_at + 3] = dup[lm_at]  # the second landmark takes the first one's id
    bad_cases.append((dims, dup, "appears twice"))
    for d, arr, message in bad_cases:
        with pytest.raises(BadMessage, match=message) as caught:
            decode(d, arr)
        assert "\n" not in str(caught.value)
    ex = Explorer(ExploreParams(selector="explorb"))
    ex.set_graph(dims, data)
    with pytest.raises(BadMessage):
        ex.set_graph(dims, data[:-1])
    assert ex.graph is not None  # the previous graph stays
    assert Pose2(*ex.graph.graph.poses[-1]).distance_to(slam.pose) < 1.0
