"""Any bytes into the loaders: a typed project error (one line) or a result, never another exception.

The map loader (YAML and image), the original-CSV importer and both model loaders (the DQN's torch
file, the learned selector's JSON) get arbitrary bytes and mutations of valid files.
"""

from __future__ import annotations

import hashlib
import io
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from explorl.core.errors import ExplorlError
from explorl.store.original_csv import read_file
from explorl.world.map_io import load_map, save_map

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
VALID_ROW = (
    "[1.0, 2.0];[0.0, 0.0, 0.0, 1.0];[[1.0, 1.0], [2.0, 2.0]] + [[0.0, 0.0]] * 8;"
    "[[5.0], [3.0]] + [[0]] * 8;[1.0, 1.0]"
)


def _typed(load: Callable[[Path], object], path: Path) -> None:
    """``load(path)`` succeeds or raises a one-line ExplorlError; anything else fails the test."""
    try:
        load(path)
    except ExplorlError as exc:
        assert str(exc) and "\n" not in str(exc).strip()


def _mutate(data: bytes, edits: list[tuple[int, int]]) -> bytes:
    out = bytearray(data)
    for pos, val in edits:
        if out:
            out[pos % len(out)] = val
    return bytes(out)


EDITS = st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 255)), max_size=12)


@FUZZ
@given(yaml_bytes=st.binary(max_size=400))
def test_any_yaml_bytes(tmp_path: Path, yaml_bytes: bytes) -> None:
    path = tmp_path / "map.yaml"
    path.write_bytes(yaml_bytes)
    _typed(load_map, path)


@pytest.fixture(scope="module")
def valid_map(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from explorl.world.gridmap import GridMap

    data = np.zeros((20, 30), np.int8)
    data[5:8, 3:9] = 100
    data[12:, :4] = -1
    return save_map(GridMap(data, 0.1), tmp_path_factory.mktemp("m") / "map.yaml")


@FUZZ
@given(edits=EDITS, which=st.sampled_from(["yaml", "image"]))
def test_mutated_map_files(tmp_path: Path, valid_map: Path, edits: list, which: str) -> None:
    folder = tmp_path / "m"
    folder.mkdir(exist_ok=True)
    for f in valid_map.parent.iterdir():
        data = f.read_bytes()
        is_target = (f.suffix == ".yaml") == (which == "yaml")
        (folder / f.name).write_bytes(_mutate(data, edits) if is_target else data)
    _typed(load_map, folder / "map.yaml")


@FUZZ
@given(data=st.binary(max_size=600))
def test_any_csv_bytes(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "run.csv"
    path.write_bytes(data)
    _typed(read_file, path)


@FUZZ
@given(edits=EDITS)
def test_mutated_csv_rows(tmp_path: Path, edits: list) -> None:
    import ast

    row = ";".join(repr(ast.literal_eval(p)) if "*" not in p else repr(eval(p)) for p in VALID_ROW.split(";"))
    path = tmp_path / "run.csv"
    path.write_bytes(_mutate((row + "\n").encode(), edits))
    _typed(read_file, path)


def _with_sum(path: Path, payload: bytes) -> Path:
    path.write_bytes(payload)
    Path(str(path) + ".sha256").write_text(f"{hashlib.sha256(payload).hexdigest()}  {path.name}\n")
    return path


@FUZZ
@given(data=st.binary(max_size=600))
def test_any_learned_model_bytes(tmp_path: Path, data: bytes) -> None:
    from explorl.rl.learned import load_model

    _typed(load_model, _with_sum(tmp_path / "m.json", data))


@FUZZ
@given(edits=EDITS)
def test_mutated_learned_models(tmp_path: Path, edits: list) -> None:
    from explorl.rl.learned import LinearModel, load_model

    good = LinearModel({"size": 0.3, "visits": -1.0}, meta={"n": 1}).to_json().encode()
    _typed(load_model, _with_sum(tmp_path / "m.json", _mutate(good, edits)))


@FUZZ
@given(data=st.binary(max_size=600), edits=EDITS)
def test_any_torch_model_bytes(tmp_path: Path, data: bytes, edits: list) -> None:
    torch = pytest.importorskip("torch")
    from explorl.rl.paper import read_model_blob

    buf = io.BytesIO()
    torch.save({"formulation": "paper", "state_dict": {"w": torch.zeros(3)}}, buf)
    for payload in (data, _mutate(buf.getvalue(), edits)):
        _typed(read_model_blob, _with_sum(tmp_path / "m.pt", payload))
