"""Reading a model: a missing file's error points to the models of its kind, not to result files."""

from __future__ import annotations

from pathlib import Path

import pytest

from explorl.core.errors import ExplorlError
from explorl.core.fileio import read_verified, write_with_checksum


def test_a_missing_model_names_the_models_found_and_not_other_json(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    runs = tmp_path / "explorl-runs"
    (runs / "bench" / "explore").mkdir(parents=True)
    (runs / "bench" / "explore" / "summary.json").write_text("{}")
    with pytest.raises(ExplorlError, match="train one with") as err:
        read_verified("nope.json")
    assert "summary.json" not in str(err.value)
    write_with_checksum(runs / "search" / "model.json", b'{"format": "explorl-learned-selector"}')
    with pytest.raises(ExplorlError, match=r"models found: explorl-runs/search/model\.json$") as err:
        read_verified("nope.json")
    assert "summary.json" not in str(err.value)
    assert str(err.value).startswith("nope.json: cannot read the model")
