"""A watchdog that removes what a killed process leaves behind.

``python -m explorl.core.reaper PID`` records, twice a second, every descendant of process PID (with
its start time), and when PID is gone kills those still alive. Local Ray instances need it: when the
driver is SIGKILLed, Ray's per-node agents lose their parent (the raylet), ignore SIGTERM and live on.
The start time guards against a recycled PID. Linux only (it reads /proc); elsewhere it exits at once.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def _stat(pid: int) -> tuple[int, int] | None:
    """(parent pid, start time in clock ticks) of a live process, or None."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()
    if fields[0] == "Z":
        return None
    return int(fields[1]), int(fields[19])


def descendants(root: int) -> dict[int, int]:
    """Every live descendant of ``root``: pid -> start time."""
    children: dict[int, list[int]] = {}
    start: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            st = _stat(int(entry.name))
            if st is not None:
                children.setdefault(st[0], []).append(int(entry.name))
                start[int(entry.name)] = st[1]
    out: dict[int, int] = {}
    todo = [root]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out and c in start:
                out[c] = start[c]
                todo.append(c)
    return out


def watch(pid: int, period_s: float = 0.5) -> int:
    """Watch ``pid``; once it is gone, SIGKILL the descendants seen while it lived. Returns how many."""
    seen: dict[int, int] = {}
    me = os.getpid()
    while _stat(pid) is not None:
        seen.update(descendants(pid))
        time.sleep(period_s)
    killed = 0
    for p, started in seen.items():
        st = _stat(p)
        if p != me and st is not None and st[1] == started:
            try:
                os.kill(p, signal.SIGKILL)
                killed += 1
            except OSError:
                pass
    return killed


def start_reaper(pid: int | None = None) -> subprocess.Popen[bytes] | None:
    """Start the watchdog for ``pid`` (default: this process) in its own session; returns the
    ``subprocess.Popen`` to stop it after a clean shutdown (None where /proc is missing)."""
    if not Path("/proc/self/stat").exists():
        return None
    return subprocess.Popen(
        [sys.executable, "-m", "explorl.core.reaper", str(pid or os.getpid())],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


if __name__ == "__main__":
    if len(sys.argv) == 2 and Path("/proc/self/stat").exists():
        watch(int(sys.argv[1]))
