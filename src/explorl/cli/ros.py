"""``explorl ros explore`` and ``explorl ros sim``: the ROS 1 nodes (need Debian's ROS packages)."""

from __future__ import annotations

import sys

import typer

from explorl.cli.common import user_errors

ros_app = typer.Typer(
    help="ROS 1 nodes: the exploration node and explorl's simulator as a ROS robot.", no_args_is_help=True
)

_PASS = {"allow_extra_args": True, "ignore_unknown_options": True}


@ros_app.command("explore", context_settings=_PASS)
def explore_command(ctx: typer.Context) -> None:
    """Frontier exploration node: /map + tf (or odometry) in, move_base goals and RViz markers out.

    Parameters are private ROS parameters, set on the command line as _NAME:=VALUE (selector,
    map_topic, pose_source, odom_topic, global_frame, robot_frame, move_base, decide_period_s,
    goal_timeout_s, server_timeout_s, retry_radius_m, blacklist_after, blacklist_radius_m,
    stop_after_empty, empty_wait_s, empty_turn_rad, seed, summary; and more); see docs/ros.md."""
    with user_errors():
        from explorl.ros.explore_node import run_explore_node

        code = run_explore_node([sys.argv[0], *ctx.args])
    raise typer.Exit(code)


@ros_app.command("sim", context_settings=_PASS)
def sim_command(ctx: typer.Context) -> None:
    """explorl's simulator as a ROS robot: /map (from SLAM), /odom, /scan, tf, /clock; a move_base
    action server that drives with explorl's planner.

    Parameters as _NAME:=VALUE: world, seed, perfect_slam, rate (simulated seconds per wall second),
    publish_clock, map_period_s, scan_period_s, abort_goals, map_frame, odom_frame, robot_frame,
    duration_s; see docs/ros.md."""
    with user_errors():
        from explorl.ros.nodes import run_sim_node

        code = run_sim_node([sys.argv[0], *ctx.args])
    raise typer.Exit(code)
