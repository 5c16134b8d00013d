"""The robot's collision test in one compiled call: is a disc at (x, y) clear of the truth's solid
cells, exactly as :meth:`~explorl.world.world.World.clearance_at` ``(x, y) >= radius`` decides it.

``World.clearance_at`` reads a tile of the truth's capped clearance (a distance transform computed on
first use), through two Python calls and a dictionary look-up per test: ~1.6 us, twice a simulation
step. :func:`disc_clear` finds the nearest solid cell itself, within the few cells that can decide the
test, and forms the clearance from that squared distance with the same float operations as
``GridMap.clearance_m`` (scipy's transform takes the square root of the same integer sum), so the
answer is the tile's bit for bit.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from explorl.world.frame_kernels import to_cell


@nb.njit(cache=True, nogil=True)
def disc_clear(solid: np.ndarray, geo: np.ndarray, x: float, y: float, radius: float, cap: float) -> bool:
    """``clearance(x, y) >= radius``: ``solid`` the truth's cells (nonzero: not free), ``geo`` its frame
    (:func:`~explorl.world.frame_kernels.geometry`), ``cap`` the clearance cap (``CLEARANCE_CAP_M``;
    the caller keeps ``radius <= cap``). Outside the map the clearance is 0.

    The clearance of a free cell is its centre's distance to the nearest solid cell, less half a cell,
    capped. A solid cell more than ``k = ceil(radius / res + 0.5) + 1`` cells away along either axis
    is further than ``radius`` plus half a cell, so it cannot make the test fail: when the nearest
    solid cell lies outside that square, the square's nearest one (or none) passes the test too."""
    h, w = solid.shape
    ix, iy = to_cell(geo, x, y)
    if ix < 0 or iy < 0 or ix >= w or iy >= h or solid[iy, ix]:
        return 0.0 >= radius
    res = geo[4]
    k = math.ceil(radius / res + 0.5) + 1
    best = -1
    for dy in range(max(-k, -iy), min(k, h - 1 - iy) + 1):
        row = iy + dy
        for dx in range(max(-k, -ix), min(k, w - 1 - ix) + 1):
            if solid[row, ix + dx]:
                d2 = dx * dx + dy * dy
                if best < 0 or d2 < best:
                    best = d2
    if best < 0:
        return cap >= radius
    # GridMap.clearance_m: edt = min(sqrt(d2) * res, cap + res / 2); the cap where edt reaches it,
    # else min(max(edt - res / 2, 0), cap)
    top = cap + 0.5 * res
    edt = math.sqrt(float(best)) * res
    if edt > top:
        edt = top
    if edt >= top:
        value = cap
    else:
        value = edt - 0.5 * res
        if value < 0.0:
            value = 0.0
        if value > cap:
            value = cap
    return value >= radius
