"""How much of a run is compiled code (``explorl bench profile --kernels``): every call from Python into
one of the package's numba kernels, timed one by one.

Each module of the package that binds a numba dispatcher gets, for the duration, a wrapper in its
place that times the call (about 1 us a call added). Calls between compiled functions do not pass
through Python and are counted in their caller. What is not timed here counts as Python: numpy's
array operations, gtsam's calls (iSAM2's updates are the back end's own timer, which the profile
adds), scipy's. So the Python share it prints is an upper bound.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from numba.core.registry import CPUDispatcher

KernelTimes = dict[str, list[float]]
"""kernel name -> [calls, seconds]"""


def _name(d: Any) -> str:
    f = getattr(d, "py_func", None)
    if f is None:
        return repr(d)
    return f"{f.__module__.removeprefix('explorl.')}.{f.__qualname__}"


@contextmanager
def timing_kernels(prefix: str = "explorl.") -> Iterator[KernelTimes]:
    """Time every call from Python into a numba kernel bound in a loaded module under ``prefix``;
    yields the times as they accumulate. The modules get their own dispatchers back on exit."""
    times: KernelTimes = {}
    depth = [0]
    patched: list[tuple[object, str, object]] = []

    def wrap(d: Any, name: str) -> Callable[..., Any]:
        row = times.setdefault(name, [0.0, 0.0])

        def timed(*args: Any, **kwargs: Any) -> Any:
            if depth[0]:
                return d(*args, **kwargs)
            depth[0] += 1
            t0 = time.perf_counter()
            try:
                return d(*args, **kwargs)
            finally:
                depth[0] -= 1
                row[0] += 1
                row[1] += time.perf_counter() - t0

        return timed

    try:
        for mod_name, mod in list(sys.modules.items()):
            if not mod_name.startswith(prefix) or mod is None:
                continue
            for attr, value in list(vars(mod).items()):
                if isinstance(value, CPUDispatcher):
                    patched.append((mod, attr, value))
                    setattr(mod, attr, wrap(value, _name(value)))
        yield times
    finally:
        for owner, attr, original in reversed(patched):
            setattr(owner, attr, original)


def kernel_rows(times: KernelTimes, most: int = 12) -> list[tuple[str, int, float]]:
    """(kernel, calls, seconds) of the ``most`` dearest kernels, dearest first; the rest as one row."""
    rows = sorted(((k, int(n), s) for k, (n, s) in times.items() if n), key=lambda r: -r[2])
    head, tail = rows[:most], rows[most:]
    if tail:
        calls, secs = sum(n for _, n, _ in tail), sum(s for _, _, s in tail)
        head.append((f"the other {len(tail)} kernels", calls, secs))
    return head
