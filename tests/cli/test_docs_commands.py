"""Every ``explorl ...`` command line in the README and docs/ parses: the subcommand exists, every
option is known and every value has the right type (the command is not run). So the docs cannot drift
from the CLI again (issue 15, items 1 and 5)."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
import typer

from explorl.cli.main import app

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _command_lines(path: Path) -> list[tuple[str, str]]:
    """(where, line) for every ``explorl`` command in the fenced code blocks of ``path``, with
    continuation lines joined and comments, ``&`` and optional ``[--flag]`` markers removed."""
    out = []
    in_code = False
    pending = ""
    for no, raw in enumerate(path.read_text().splitlines(), 1):
        if raw.strip().startswith("```"):
            in_code = not in_code
            continue
        if not in_code:
            continue
        line = pending + raw.strip()
        if line.endswith("\\"):
            pending = line[:-1] + " "
            continue
        pending = ""
        line = re.sub(r"\s+#.*$", "", line).rstrip(" &")
        line = re.sub(r"\s\[[^\]]*\]", "", line)  # 'explorl reproduce [--quick]': the optional part
        if line.startswith("explorl "):
            out.append((f"{path.name}:{no}", line))
    return out


LINES = [item for path in DOCS for item in _command_lines(path)]


def test_the_docs_hold_command_lines() -> None:
    assert len(LINES) >= 30  # the README's command block alone has 30


def _parse(args: list[str]) -> None:
    """Parse ``args`` through explorl's command tree without running anything (typer's own click:
    groups are the commands with ``resolve_command``; its usage errors have ``format_message``)."""
    cmd = typer.main.get_command(app)
    name = "explorl"
    while True:
        ctx = cmd.make_context(name, list(args), resilient_parsing=False)
        if not hasattr(cmd, "resolve_command"):
            return
        rest = [*ctx._protected_args, *ctx.args]
        if not rest:
            return
        sub_name, sub, args = cmd.resolve_command(ctx, rest)
        assert sub is not None and sub_name is not None
        cmd, name = sub, sub_name


@pytest.mark.parametrize(("where", "line"), LINES, ids=[w for w, _ in LINES])
def test_documented_command_line_parses(where: str, line: str) -> None:
    args = shlex.split(line)[1:]
    if args[:1] == ["ros"] and len(args) > 2:
        args = args[:2]  # ROS nodes take rosparam-style arguments (_world:=aws_house) as ROS does
    try:
        _parse(args)
    except Exception as exc:  # typer's vendored click.UsageError
        if not hasattr(exc, "format_message"):
            raise
        pytest.fail(f"{where}: `{line}` does not parse: {exc.format_message()}")


@pytest.mark.parametrize(
    "line",
    ["explorl explore --selectr nearest", "explorl bench explore --jobs x", "explorl maps shw aws_house",
     "explorl train"],
)  # fmt: skip
def test_a_drifted_command_line_is_caught(line: str) -> None:
    with pytest.raises(Exception) as caught:
        _parse(shlex.split(line)[1:])
    message = caught.value.format_message()  # type: ignore[attr-defined]
    assert re.search(r"No such option|Invalid value|No such command|Missing option", message), message


def test_the_commands_the_demo_prints_next_parse(tmp_path: Path) -> None:
    from explorl.cli.experiment import next_steps

    model = tmp_path / "experiments" / "aws_house-quick-models" / "dueling_ddqn_4.pt"
    text = next_steps("aws_house", tmp_path, model, tmp_path / "report.html")
    commands = [
        re.sub(r"\s+#.*$", "", ln.strip()) for ln in text.splitlines() if ln.strip().startswith("explorl ")
    ]
    assert len(commands) == 2 and f"dqn:{model}" in commands[0] and f"-w {tmp_path}" in commands[0]
    for line in commands:
        _parse(shlex.split(line)[1:])
