"""Options shared by every command, and the one place errors become one-line messages."""

from __future__ import annotations

import json
import logging
import sqlite3
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table
from rich.text import Text

from explorl.core.errors import ExplorlError
from explorl.core.fileio import atomic_write_text

# Rich draws 80 columns when the output is not a terminal (a log, a pipe, CI), which cut the tables'
# labels ("dqn…"); tables then get room for their widest cell instead
NOT_A_TERMINAL_WIDTH = 200
console = Console(width=None if sys.stdout.isatty() else NOT_A_TERMINAL_WIDTH)
err_console = Console(stderr=True)

WorkspaceOpt = Annotated[
    Path, typer.Option("--workspace", "-w", help="folder holding the database and artifacts of every command")
]
SeedOpt = Annotated[int, typer.Option("--seed", help="seed of every random stream of the run", min=0)]
JobsOpt = Annotated[
    int, typer.Option("--jobs", "--workers", help="parallel episodes (default: one per core)", min=0)
]
"""parallel episodes, the same name in every command (``--workers`` is the same option)"""
JsonOpt = Annotated[Path | None, typer.Option("--json", help="also write the figures to this JSON file")]
DEFAULT_WORKSPACE = Path("explorl-runs")
StartOpt = Annotated[
    str,
    typer.Option(
        "--start",
        help="start pose X,Y[,YAW] in the world's frame [m, rad] (default: the world's; a map file gets a "
        "free cell with clearance near the map origin)",
    ),
]
BudgetOpt = Annotated[
    float | None,
    typer.Option(
        "--budget",
        help="simulated-time budget [s] (default: 900 aws_house, 1800 aws_bookstore, else 12 s per m^2 of "
        "reachable free space, at least 600)",
    ),
]
DecideEveryOpt = Annotated[
    float | None,
    typer.Option(
        "--decide-every",
        help="re-decide at this period [s] while driving, when the map grew (default: the "
        "selector's own: blocking goals, a learned model's own cycle; inf: blocking)",
    ),
]


def parse_seeds(spec: str) -> list[int]:
    """Seeds from '0-19', '0,3,5' or a mix ('0-4,9'), in the order given."""
    from explorl.core.errors import ConfigError

    out: list[int] = []
    try:
        for part in spec.split(","):
            if "-" in part:
                a, b = part.split("-", 1)
                out.extend(range(int(a), int(b) + 1))
            elif part.strip():
                out.append(int(part))
    except ValueError:
        raise ConfigError(f"--seeds: expected e.g. 0-19 or 0,3,5, got {spec!r}") from None
    if not out:
        raise ConfigError(f"--seeds: no seed in {spec!r}")
    return out


def parse_candidates(text: str) -> list[str | None]:
    """``--candidates own,components,...`` -> [None (the selector's own), 'components', ...]."""
    from explorl.core.errors import ConfigError
    from explorl.decision.candidates import CANDIDATE_SETS

    out: list[str | None] = []
    for part in (p.strip() for p in text.split(",")):
        if part in ("", "own"):
            out.append(None)
        elif part in CANDIDATE_SETS:
            out.append(part)
        else:
            raise ConfigError(f"--candidates: {part!r} is not own, {', '.join(CANDIDATE_SETS)}")
    return out or [None]


def parse_cycles(text: str) -> list[float | None]:
    """``--cycles own,blocking,3`` -> [None (the selector's own), inf (blocking goals), 3.0 (re-decide
    every 3 s)]."""
    import math

    from explorl.core.errors import ConfigError

    out: list[float | None] = []
    for part in (p.strip() for p in text.split(",")):
        if part in ("", "own"):
            out.append(None)
        elif part == "blocking":
            out.append(math.inf)
        else:
            try:
                period = float(part)
            except ValueError:
                period = math.nan
            if not (math.isfinite(period) and period > 0):
                raise ConfigError(f"--cycles: {part!r} is not own, blocking or a period in seconds > 0")
            out.append(period)
    return out or [None]


def parse_start(text: str) -> tuple[float, float, float] | None:
    """``--start X,Y[,YAW]`` -> (x, y, yaw), None for ''; ConfigError naming the option otherwise."""
    import math

    from explorl.core.errors import ConfigError

    if not text.strip():
        return None
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise ConfigError(f"--start: expected X,Y or X,Y,YAW in metres and radians, got {text!r}") from None
    if len(vals) not in (2, 3) or not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"--start: expected two or three finite numbers X,Y[,YAW], got {text!r}")
    return (vals[0], vals[1], vals[2] if len(vals) == 3 else 0.0)


F = TypeVar("F", bound=Callable[..., Any])


def setup_logging(verbose: int, quiet: bool) -> None:
    level = (
        logging.WARNING
        if quiet
        else (logging.DEBUG if verbose > 1 else logging.INFO if verbose else logging.WARNING)
    )
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn explorl's input errors into one line on stderr and exit code 2."""
    try:
        yield
    except ExplorlError as exc:
        _one_line(str(exc))
        raise typer.Exit(code=2) from None
    except KeyboardInterrupt:
        err_console.print(
            "interrupted: what finished is stored; the same command resumes", markup=False, highlight=False
        )
        raise typer.Exit(code=130) from None
    except sqlite3.OperationalError as exc:  # after the store opened: a full disk, a read-only file
        _one_line(f"the workspace store could not be written (sqlite: {exc})")
        raise typer.Exit(code=2) from None
    except sqlite3.DatabaseError as exc:  # a damaged page met after the store opened
        _one_line(f"the workspace store is damaged or unreadable (sqlite: {exc}); move explorl.db aside")
        raise typer.Exit(code=2) from None
    except OSError as exc:  # a read-only workspace, a full disk: the file and the reason
        where = f"{exc.filename}: " if exc.filename else ""
        _one_line(f"{where}{exc.strerror or exc}")
        raise typer.Exit(code=2) from None


def _one_line(msg: str) -> None:
    """``error: MSG`` on stderr, printed literally (file names and values may hold '[...]')."""
    err_console.print(Text.assemble(("error: ", "bold red"), msg), highlight=False, soft_wrap=True)


def print_table(title: str, columns: list[str], rows: Sequence[Sequence[str]]) -> None:
    """A table printed literally: '[s]' in a header or 'learned [components]' in a cell is text, not
    Rich markup (which would swallow the brackets)."""
    table = Table(title=Text(title), title_justify="left")
    for c in columns:
        table.add_column(Text(c))
    for r in rows:
        table.add_row(*[Text(str(v)) for v in r])
    console.print(table)


def write_json(path: Path, payload: dict[str, Any]) -> None:
    """Atomic JSON write."""
    atomic_write_text(path, json.dumps(payload, indent=2) + "\n")


def is_tty() -> bool:
    return sys.stderr.isatty()


def sim_progress(label: str, counts: bool = False) -> Progress:
    """The progress bar of a simulated run (label, bar, ``counts``: done / total, a status field,
    elapsed time); silent when the output is not a terminal. Use as a context manager; tasks take
    ``status=""``."""
    return Progress(
        TextColumn(label),
        BarColumn(),
        *([MofNCompleteColumn()] if counts else []),
        TextColumn("{task.fields[status]}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
        disable=not console.is_terminal,
    )
