"""explorl: active visual-graph SLAM exploration with deep-RL frontier selection.

A fast Python re-implementation of ExplORB-SLAM (Placed et al., 2022) and the ExplORB-SLAM-RL study
(Leong, 2023). Layers and data flow: ``docs/architecture.md``.
"""

__version__ = "0.1.0"
