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
import sys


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
