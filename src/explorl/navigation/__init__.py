"""Navigation: costmap, global planner, path follower."""
