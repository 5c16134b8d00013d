"""Atomic file writes: a reader sees the old file or the new one, never a half-written one."""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path


def atomic_write_bytes(path: str | Path, payload: bytes) -> Path:
    """Write ``payload`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


_SAFE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}")


def check_name(name: str, what: str) -> str:
    """``name`` if it is one plain path component (letters, digits, ``_ . + -``, not starting with
    ``.``, at most 100 characters), else a ConfigError naming ``what``: user-given names become
    folders and files in the workspace and must not leave it."""
    from explorl.core.errors import ConfigError

    if not isinstance(name, str) or not _SAFE_NAME.fullmatch(name):
        raise ConfigError(
            f"{what}: {name!r} must be letters, digits, '_', '.', '+' or '-' (no path, not starting with '.')"
        )
    return name


def slug(text: str) -> str:
    """``text`` as one safe path component (anything else becomes ``_``)."""
    out = re.sub(r"[^A-Za-z0-9_.+-]+", "_", text).lstrip(".")[:100]
    return out or "_"
