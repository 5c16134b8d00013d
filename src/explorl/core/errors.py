"""Error types. Every user-facing error renders as one line naming the file and field at fault."""

from __future__ import annotations

from pathlib import Path


class ExplorlError(Exception):
    """Base class of the errors explorl raises for bad input; the CLI prints them as one line."""


class ConfigError(ExplorlError):
    """A bad configuration value (field named in the message)."""


class MapFormatError(ExplorlError):
    """A map file (map_server YAML + image) that cannot be used.

    The message reads ``<file>: <field>: <what is wrong>``.
    """

    def __init__(self, path: str | Path, field: str, message: str) -> None:
        self.path = Path(path)
        self.field = field
        self.detail = message
        super().__init__(f"{self.path}: {field}: {message}")
