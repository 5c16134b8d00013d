"""The SQLite store and the original CSV layout."""

from __future__ import annotations

import json
import math
import sqlite3
from dataclasses import replace

import pytest
from typer.testing import CliRunner

from explorl.cli.main import app
from explorl.store import CandidateRow, DecisionRow, Store
from explorl.store.original_csv import (
    DatasetFormatError,
    export_dataset,
    format_row,
    import_folder,
    parse_row,
    read_file,
    write_file,
)


def _decision(n: int = 3, chosen: int = 1, yaw: float = 0.7) -> DecisionRow:
    cands = tuple(CandidateRow(1.0 + i, -2.0 + 0.5 * i, 100.0 + 10 * i, 1.5, 0.3, 2.0 + i) for i in range(n))
    return DecisionRow(12.5, 0.25, -1.5, yaw, cands, chosen, "reached", 20.0, 3.5)


def test_store_round_trip(tmp_path) -> None:
    with Store(tmp_path / "x.db") as store:
        ep = store.add_episode(
            world="aws_house",
            selector="explorb",
            seed=3,
            dataset="aws_house/2",
            decisions=[_decision(), _decision(2, 0)],
            config={"a": 1},
            metrics={"completed": True, "exploration_time": 500.0},
        )
        back = store.decisions(ep)
        assert len(back) == 2
        # every field, the heading through the quaternion, which the read row also keeps as recorded
        assert replace(back[0], quat=None) == _decision()
        assert back[0].quat == pytest.approx(_decision().quaternion)
        (e,) = store.episodes("aws_house/2")
        assert e.completed is True and e.exploration_time == 500.0 and e.seed == 3 and e.config_hash
        assert store.datasets() == {"aws_house/2": 1}


def test_a_failed_episode_write_leaves_nothing(tmp_path) -> None:
    with Store(tmp_path / "x.db") as store:
        store.add_episode(world="w", selector="s", decisions=[_decision()], dataset="d")
        bad = DecisionRow(1.0, 0.0, 0.0, 0.0, (CandidateRow(1.0, 1.0),), 0)
        # a candidate with a non-numeric coordinate fails inside the transaction
        broken = DecisionRow(1.0, 0.0, 0.0, 0.0, (CandidateRow(object(), 1.0),), 0)  # type: ignore[arg-type]
        with pytest.raises(sqlite3.Error):
            store.add_episode(world="w", selector="s", decisions=[bad, broken], dataset="d")
        assert store.datasets() == {"d": 1}
        assert sum(len(store.decisions(e.id)) for e in store.episodes()) == 1


def test_deleting_a_dataset_cascades(tmp_path) -> None:
    with Store(tmp_path / "x.db") as store:
        ep = store.add_episode(world="w", selector="s", decisions=[_decision()], dataset="d")
        assert store.delete_dataset("d") == 1
        assert store.decisions(ep) == []
        n = store._db.execute("SELECT COUNT(*) FROM candidates").fetchone()[0]
        assert n == 0


def test_not_a_database(tmp_path) -> None:
    p = tmp_path / "junk.db"
    p.write_bytes(b"this is not sqlite" * 100)
    from explorl.core.errors import ExplorlError

    with pytest.raises(ExplorlError, match=r"junk\.db: not an explorl database"):
        Store(p)
    (tmp_path / "folder.db").mkdir()  # cannot be opened at all: not called a wrong database
    with pytest.raises(ExplorlError, match=r"folder\.db: cannot use the store \(unable to open"):
        Store(tmp_path / "folder.db")


def test_original_row_format_round_trip() -> None:
    d = _decision()
    line = format_row(d)
    assert line is not None
    fields = line.split(";")
    assert len(fields) == 5
    assert len(json.loads(fields[2])) == 10 and json.loads(fields[2])[3] == [0.0, 0.0]
    assert json.loads(fields[3])[3] == [0]
    assert json.loads(fields[4]) == [2.0, -1.5]  # the chosen centroid
    qz, qw = json.loads(fields[1])[2:]
    assert math.isclose(2 * math.atan2(qz, qw), 0.7)
    back = parse_row(line, "f:1")
    assert back.chosen == 1 and len(back.candidates) == 3
    assert [c.utility for c in back.candidates] == [100.0, 110.0, 120.0]
    assert math.isclose(back.yaw, 0.7)


def test_rows_with_fewer_than_two_centroids_are_not_written() -> None:
    assert format_row(_decision(1, 0)) is None


def test_more_than_ten_centroids_keep_the_ten_best(caplog, tmp_path) -> None:
    d = _decision(12, chosen=0)  # the chosen one has the lowest utility
    line = format_row(d, "run.csv: ")
    assert "keeping the 10" in caplog.text
    caplog.clear()
    write_file(tmp_path / "r.csv", [d] * 30)  # a run: no warning per decision (issue 15)
    assert "keeping" not in caplog.text and not [r for r in caplog.records if r.levelname == "WARNING"]
    back = parse_row(line, "f:1")
    assert len(back.candidates) == 10
    assert (back.candidates[back.chosen].x, back.candidates[back.chosen].y) == (1.0, -2.0)


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("[0,0];[0,0,0,1];[]", "expected 5"),
        ("[0,0];[0,0,0,1];[[1,1]]*10;[[1]]*10;[1,1]", "not a Python literal"),
        ("[0];[0,0,0,1];" + str([[1, 1]] * 10) + ";" + str([[1]] * 10) + ";[1,1]", "position"),
        ("[0,0];[0,0,0,1];" + str([[1, 1]] * 9) + ";" + str([[1]] * 9) + ";[1,1]", "10 centroid slots"),
        (
            "[0,0];[0,0,0,1];" + str([[1, 1]] * 10) + ";" + str([[1]] * 10) + ";[5,5]",
            "not one of the centroids",
        ),
        ("[0,0];[0,0,0,1];" + str([[0.0, 0.0]] * 10) + ";" + str([[0]] * 10) + ";[0,0]", "no centroid"),
    ],
)
def test_malformed_rows_name_file_and_line(tmp_path, line: str, message: str) -> None:
    p = tmp_path / "run.csv"
    good = format_row(_decision())
    p.write_text(good + "\n" + line + "\n")
    with pytest.raises(DatasetFormatError, match=rf"run.csv:2: .*{message}"):
        read_file(p)


def test_a_file_that_is_not_text_is_one_line(tmp_path) -> None:
    p = tmp_path / "run.csv"
    p.write_bytes(b"\xff\xfe[1,2];[0,0,0,1]\n")
    with pytest.raises(DatasetFormatError, match=r"run\.csv: not UTF-8 text \(byte 0\)"):
        read_file(p)


def test_folder_import_and_export(tmp_path) -> None:
    root = tmp_path / "train_data" / "aws_house"
    for n in (1, 2):
        for k in range(n):
            write_file(root / str(n) / f"{k:02d}-abcd.csv", [_decision(), _decision(4, 2)])
    with Store(tmp_path / "x.db") as store:
        assert import_folder(store, root) == {"aws_house/1": (1, 0), "aws_house/2": (2, 0)}
        # idempotent: the same files again add nothing; an edited file is a new run
        assert import_folder(store, root) == {"aws_house/1": (0, 1), "aws_house/2": (0, 2)}
        assert store.datasets() == {"aws_house/1": 1, "aws_house/2": 2}
        write_file(root / "1" / "00-abcd.csv", [_decision(), _decision(3, 1)])
        assert import_folder(store, root)["aws_house/1"] == (1, 0)
        assert store.datasets() == {"aws_house/1": 2, "aws_house/2": 2}
        paths = export_dataset(store, "aws_house/2", tmp_path / "out")
        assert [p.parent.name for p in paths] == ["2", "2"] and paths[0].parent.parent.name == "aws_house"
        assert read_file(paths[0])[1].chosen == 2
        with pytest.raises(DatasetFormatError, match="dataset 'nope'"):
            export_dataset(store, "nope", tmp_path / "out")
        # a name that is not <env>/<N> keeps every part (an experiment's dataset keeps its name)
        store.add_episode(world="w", selector="s", seed=0, dataset="experiment/abc", decisions=[_decision()])
        (p,) = export_dataset(store, "experiment/abc", tmp_path / "out")
        assert p.parent == tmp_path / "out" / "experiment" / "abc" / "1"
    with pytest.raises(DatasetFormatError, match="no <N>/"):
        import_folder(Store(tmp_path / "y.db"), tmp_path / "out" / "aws_house" / "2")


def test_collect_stats_export_from_the_command_line(tmp_path) -> None:
    runner = CliRunner()
    ws = str(tmp_path / "ws")
    r = runner.invoke(
        app, ["dataset", "collect", "--world", "house:2", "--runs", "2", "--selector", "explorb", "-w", ws]
    )
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["dataset", "stats", "-w", ws])
    assert r.exit_code == 0 and "house:2/2" in r.output, r.output
    again = ["dataset", "collect", "--world", "house:2", "--runs", "2", "--selector", "explorb", "-w", ws]
    r = runner.invoke(app, again)  # idempotent: nothing runs, nothing is added
    said = " ".join(r.output.split())
    assert r.exit_code == 0 and "stored 0 episodes" in said and "2 were stored already" in said
    with Store(tmp_path / "ws" / "explorl.db") as store:
        eps = store.episodes("house:2/2")
        assert len(eps) == 2
        rows = [d for e in eps for d in store.decisions(e.id)]
        assert rows and all(
            d.outcome in ("reached", "aborted", "cancelled", "replaced", "unfinished") for d in rows
        )
        scored = [d for d in rows if len(d.candidates) > 1]
        assert scored and all(d.best == d.chosen for d in scored)  # explorb takes the argmax
    r = runner.invoke(
        app, ["dataset", "export", "--dataset", "house:2/2", "--out", str(tmp_path / "o"), "-w", ws]
    )
    assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["dataset", "import", str(tmp_path / "missing"), "-w", ws])
    assert r.exit_code == 2 and "not a folder" in r.output


def test_an_imported_row_goes_through_the_store_byte_for_byte(tmp_path) -> None:
    """qx, qy of the recorded quaternion are kept (the original writes its own floats there), so an
    original line read, stored and written back is the same line."""
    cents = [[1.1, -2.3], [0.7, 4.05]] + [[0.0, 0.0]] * 8
    utils = [[1234.5], [99.25]] + [[0]] * 8
    line = ";".join(
        [
            "[1.25, -0.5]",
            "[0.0012, -0.0034, 0.29552020666133955, 0.955336489125606]",
            str(cents),
            str(utils),
            "[0.7, 4.05]",
        ]
    )
    row = parse_row(line, "f:1")
    with Store(tmp_path / "s.db") as store:
        ep = store.add_episode(world="w", selector="imported", seed=0, dataset="d/1", decisions=[row])
        back = store.decisions(ep)
    assert format_row(back[0]) == line


def test_a_second_writer_is_refused_while_the_lock_is_held(tmp_path) -> None:
    import os

    from explorl.core.errors import ExplorlError
    from explorl.core.fileio import exclusive_lock

    lock = tmp_path / "locks" / "x.lock"
    with exclusive_lock(lock, "experiment 'x'"):
        assert lock.read_text() == str(os.getpid())
        with pytest.raises(ExplorlError, match=rf"experiment 'x' is being written .*pid {os.getpid()}"):
            with exclusive_lock(lock, "experiment 'x'"):
                pass
    with exclusive_lock(lock, "experiment 'x'"):  # released with the block
        pass


def test_a_config_is_stored_once_and_old_duplicates_are_removed(tmp_path) -> None:
    import sqlite3

    from explorl.store.db import SCHEMA

    path = tmp_path / "old.db"
    with sqlite3.connect(path) as db:  # a database from before the UNIQUE key, with duplicates
        db.executescript(SCHEMA)
        for h, m in (("a", '{"failed": true}'), ("a", "{}"), ("a", "{}"), ("b", "{}")):
            db.execute(
                "INSERT INTO episodes (dataset, world, selector, config_hash, metrics_json)"
                " VALUES ('d', 'w', 's', ?, ?)",
                (h, m),
            )
    with Store(path) as store:
        assert store.deduplicated == 2
        eps = store.episodes("d")
        assert [(e.config_hash, e.metrics) for e in eps] == [("a", {}), ("b", {})]
        cfg = {"seed": 1}
        first = store.add_episode(
            world="w", selector="s", decisions=[], dataset="d", config=cfg, metrics={"failed": True}
        )
        second = store.add_episode(world="w", selector="s", decisions=[_decision()], dataset="d", config=cfg)
        third = store.add_episode(world="w", selector="s", decisions=[_decision()], dataset="d", config=cfg)
        assert second == third and store.already_stored == 1 and first is not None
        assert len(store.episodes("d")) == 3 and len(store.decisions(second)) == 1
        # another dataset may hold the same config
        store.add_episode(world="w", selector="s", decisions=[], dataset="e", config=cfg)
        assert store.datasets() == {"d": 3, "e": 1}
    with Store(path) as store:
        assert store.deduplicated == 0


def test_a_store_locked_while_another_process_creates_it_is_opened_once_free(tmp_path, monkeypatch) -> None:
    """SQLite reports a journal-mode switch in progress elsewhere as 'locked' at once: the open waits."""
    import explorl.store.db as db
    from explorl.core.errors import ExplorlError

    real = sqlite3.connect
    busy = {"left": 3}

    class Flaky:
        def __init__(self, conn: sqlite3.Connection) -> None:
            self.conn = conn

        def execute(self, sql: str, *args: object) -> object:
            if "journal_mode" in sql and busy["left"] > 0:
                busy["left"] -= 1
                raise sqlite3.OperationalError("database is locked")
            return self.conn.execute(sql, *args)

        def __getattr__(self, name: str) -> object:
            return getattr(self.conn, name)

    monkeypatch.setattr(db.sqlite3, "connect", lambda *a, **k: Flaky(real(*a, **k)))
    with Store(tmp_path / "a.db") as store:  # locked three times, then free
        assert store.episodes() == []
    assert busy["left"] == 0
    busy["left"] = 10**6  # locked for good: refused after the retry time, with one line
    monkeypatch.setattr(db, "OPEN_RETRY_S", 0.2)
    with pytest.raises(ExplorlError, match=r"b\.db: cannot use the store \(database is locked\)"):
        Store(tmp_path / "b.db")
