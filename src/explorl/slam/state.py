"""The SLAM system's small types: tracking state, events, the sensor feed it reads, a growing array."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol

import numpy as np

from explorl.sensors.camera import LandmarkObservation
from explorl.sensors.scans import Scan


class TrackingState(StrEnum):
    NOT_INITIALISED = "not_initialised"
    OK = "ok"
    LOST = "lost"


@dataclass(frozen=True)
class SlamEvent:
    t: float
    """simulated time [s]"""
    kind: str
    """'initialised' | 'lost' | 'relocalised' | 'loop_closure'"""
    keyframe: int
    """the newest keyframe at the time"""
    value: float = 0.0
    """loop_closure: the largest shift of an old keyframe [m]; lost/relocalised: mapped landmarks seen"""


class SensorFeed(Protocol):
    """What the SLAM reads at the current step (the simulator or a ROS bridge provides it)."""

    def observe(self) -> LandmarkObservation: ...

    def depth_scan(self) -> Scan: ...


class Growing:
    """An append-only float array [N, *shape] with amortised growth."""

    def __init__(self, shape: tuple[int, ...], dtype: type = np.float64):
        self._data: np.ndarray = np.zeros((16, *shape), dtype=dtype)
        self.n = 0

    def append(self, row: np.ndarray) -> None:
        if self.n == len(self._data):
            self._data = np.concatenate([self._data, np.zeros_like(self._data)])
        self._data[self.n] = row
        self.n += 1

    def replace(self, rows: np.ndarray) -> None:
        """Overwrite the contents with ``rows`` (same row shape)."""
        if len(rows) > len(self._data):
            self._data = np.zeros((2 * len(rows), *self._data.shape[1:]), dtype=self._data.dtype)
        self._data[: len(rows)] = rows
        self.n = len(rows)

    @property
    def view(self) -> np.ndarray:
        return self._data[: self.n]
