"""Atomic file writes: a reader sees the old file or the new one, never a half-written one."""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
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


def write_with_checksum(path: str | Path, payload: bytes) -> str:
    """Write ``payload`` atomically with ``PATH.sha256`` beside it (what :func:`read_verified`
    checks); returns the sha256."""
    import hashlib

    digest = hashlib.sha256(payload).hexdigest()
    atomic_write_bytes(path, payload)
    atomic_write_bytes(Path(str(path) + ".sha256"), f"{digest}  {Path(path).name}\n".encode())
    return digest


def _models_hint(path: Path) -> str:
    """'; models found: ...' with up to three models of the same kind under ./explorl-runs (the default
    workspace), so a path copied from the docs points to what ``make demo`` or ``explorl train`` wrote.
    A model is a file of the same suffix with its checksum beside it (:func:`write_with_checksum`), so
    the JSON files of results and summaries are not offered as models."""
    found = sorted(Path("explorl-runs").glob(f"**/*{path.suffix}")) if path.suffix else []
    found = [f for f in found if f.is_file() and Path(str(f) + ".sha256").is_file()][:3]
    if not found:
        return "; train one with `explorl train` or `explorl train-online`, or run `make demo`"
    return "; models found: " + ", ".join(str(f) for f in found)


def read_verified(path: str | Path) -> bytes:
    """The bytes of ``path`` after checking the sha256 file beside it: required (a file without one
    is refused unless ``EXPLORL_TRUST_UNVERIFIED=1``), one-line errors naming the file."""
    import hashlib

    from explorl.core.errors import ExplorlError

    path = Path(path)
    try:
        payload = path.read_bytes()
    except OSError as exc:
        raise ExplorlError(f"{path}: cannot read the model ({exc.strerror}){_models_hint(path)}") from None
    sums = Path(str(path) + ".sha256")
    if not sums.exists():
        if os.environ.get("EXPLORL_TRUST_UNVERIFIED") != "1":
            raise ExplorlError(
                f"{path}: no checksum file {sums.name} beside it; refusing unverified weights "
                "(EXPLORL_TRUST_UNVERIFIED=1 loads them anyway)"
            )
        return payload
    try:
        recorded = sums.read_text().split()
    except (OSError, UnicodeDecodeError) as exc:
        raise ExplorlError(f"{sums}: cannot read the checksum ({exc.__class__.__name__})") from None
    if not recorded or recorded[0] != hashlib.sha256(payload).hexdigest():
        raise ExplorlError(f"{path}: checksum mismatch with {sums.name}")
    return payload


@contextmanager
def exclusive_lock(path: str | Path, what: str) -> Iterator[None]:
    """Hold an exclusive lock on ``path`` (created) while the block runs; a second holder is refused at
    once with one line naming ``what`` and the holder's pid. The lock is the kernel's (``flock``): it
    goes with the process, so a killed run leaves nothing to clean up."""
    import fcntl

    from explorl.core.errors import ExplorlError

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fh = open(path, "a+")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            pid = fh.read().strip() or "?"
            raise ExplorlError(
                f"{what} is being written by another explorl process (pid {pid}); "
                "rerun when it has finished (it resumes what is not stored yet)"
            ) from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        yield
    finally:
        fh.close()
