"""A battery of bad inputs: every one is refused with one line naming the file or field, exit 2.

Each case runs the real command in-process; nothing here runs an episode to its end (the refusals
come before any work, except ``--out`` into a file, which fails when the output is written).
"""

from __future__ import annotations

import hashlib
import shlex
from pathlib import Path

import pytest
from typer.testing import CliRunner

from explorl.cli.main import app

THR = "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
CASES = [
    line
    for line in (Path(__file__).with_name("bad_inputs.txt").read_text().splitlines())
    if line.strip() and not line.startswith("#")
]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("bad")
    (d / "one.pgm").write_bytes(b"P5\n1 1\n255\n\xfe")
    base = "image: one.pgm\nresolution: 0.1\norigin: [0,0,0]\n"
    (d / "one.yaml").write_text(base + THR)
    (d / "nothr.yaml").write_text(base + "negate: 0\n")
    (d / "deep.yaml").write_text("a: " + "[" * 5000 + "]" * 5000 + "\n")
    (d / "noimg.yaml").write_text(base.replace("one.pgm", "nope.pgm") + THR)
    (d / "badres.yaml").write_text(base.replace("0.1", "abc") + THR)
    (d / "badorigin.yaml").write_text(base.replace("[0,0,0]", "[0,0]") + THR)
    (d / "badthr.yaml").write_text(base + "negate: 0\noccupied_thresh: 0.1\nfree_thresh: 0.6\n")
    (d / "junk.pt").write_bytes(b"junk")
    (d / "junk.pt.sha256").write_text("x  junk.pt\n")
    (d / "nosum.pt").write_bytes(b"junk")
    bad_w = b'{"format": "explorl-learned-selector", "weights": {"size": "big"}}'
    (d / "badw.json").write_bytes(bad_w)
    (d / "badw.json.sha256").write_text(hashlib.sha256(bad_w).hexdigest() + "  badw.json\n")
    (d / "csv" / "e" / "1").mkdir(parents=True)
    (d / "csv" / "e" / "1" / "00-abcd.csv").write_bytes(b"\xff\xfe[1,2]\n")
    (d / "csv2" / "e" / "1").mkdir(parents=True)
    (d / "csv2" / "e" / "1" / "00-abcd.csv").write_text("[1,2];[0,0]\n")
    (d / "afile").write_text("x")
    return d


@pytest.mark.parametrize("line", CASES)
def test_refused_in_one_line(inputs: Path, line: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(inputs)
    r = CliRunner().invoke(app, [*shlex.split(line), "-w", str(inputs / "ws")])
    out = r.output.strip()
    assert r.exit_code == 2, out
    assert "Traceback" not in out and out.splitlines()[-1].startswith("error: "), out
    assert len(out.splitlines()) <= 2, out  # the error (after at most the start-pose line)
