"""Returning freed memory to the operating system (glibc's ``malloc_trim``).

Building a big world's truth, references and masks in blocks frees many arrays of a few MB; glibc keeps
such chunks in its heap (below its adaptive mmap threshold), so the process's resident memory stays at
its peak although Python freed them. ``trim()`` after those phases gives the pages back; elsewhere (not
glibc) it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import mmap
import sys

import numpy as np
import numpy.typing as npt


@functools.cache
def _libc() -> ctypes.CDLL | None:
    if not sys.platform.startswith("linux"):
        return None
    name = ctypes.util.find_library("c")
    try:
        lib = ctypes.CDLL(name or "libc.so.6")
        lib.malloc_trim.argtypes = [ctypes.c_size_t]
        return lib
    except (OSError, AttributeError):
        return None


def trim() -> bool:
    """Give the heap's free pages back to the OS; whether it could."""
    lib = _libc()
    return bool(lib is not None and lib.malloc_trim(0))


LAZY_ZEROS_MIN_BYTES = 1 << 20
"""arrays of at least this size get pages of their own from :func:`lazy_zeros`"""


def lazy_zeros(shape: tuple[int, ...], dtype: npt.DTypeLike) -> np.ndarray:
    """``np.zeros(shape, dtype)`` whose pages become resident only when written: a big array is an
    anonymous memory map of its own (the kernel's zero pages). ``np.zeros`` is that only when calloc
    maps fresh memory; once a big world's build has left free chunks in the heap, calloc reuses them and
    zero-fills every byte (a 4,000 x 4,000-cell occupancy grid's log-odds alone were 131 MB resident
    before a scan)."""
    dt = np.dtype(dtype)
    n = int(np.prod(shape, dtype=np.int64)) * dt.itemsize
    if n < LAZY_ZEROS_MIN_BYTES:
        return np.zeros(shape, dtype=dt)
    buf = mmap.mmap(-1, n, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
    return np.frombuffer(buf, dtype=dt).reshape(shape)
