"""The decision cycle shared by every front end (the simulator episode, the Gymnasium env, ROS).

- :mod:`~explorl.cycle.policy`: :class:`ExplorationPolicy`: candidates with exclusion, blacklist and
  the final sweep, the stop rule, the decision records;
- :mod:`~explorl.cycle.executor`: :class:`GoalExecutor`: follow, replan, blocked / progress / stuck,
  one :class:`Outcome` per goal;
- :mod:`~explorl.cycle.recovery`: :class:`LostRecovery`: the SLAM-lost state machine;
- :mod:`~explorl.cycle.registry`: selectors by name (``make_selector``), learned ones through the
  ``explorl.selectors`` entry points.
"""
