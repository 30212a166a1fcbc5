"""The run history's database: its tables are its migrations; SQLite in WAL mode where two
recorders at once lose nothing and a killed one leaves nothing; PostgreSQL on a throw-away server;
bad files and servers refused with one line. Runs come from the shared `phong-validate run` of
tests/validation/conftest.py (tiny-glossy and tiny-shadow)."""
from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
import sqlalchemy as sa
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext

from tests.builders import ROOT
from validation.errors import HistoryError
from validation.history import schema as t
from validation.history.database import open_history
from validation.history.record import load_run, read_report, record_run


def _doc(folder: Path) -> dict:
    return json.loads((folder / "metrics.json").read_text())


def _counts(db) -> dict[str, int]:
    h = open_history(db)
    try:
        with h.transaction() as conn:
            return {name: conn.execute(sa.select(sa.func.count()).select_from(table)).scalar()
                    for name, table in t.metadata.tables.items()}
    finally:
        h.close()


def _same_run(a, b) -> None:
    """Two Runs hold the same record (where they came from aside)."""
    for key in ("created", "commit", "branch", "dirty", "machine_key", "versions", "settings", "exit_status"):
        assert getattr(a, key) == getattr(b, key), key
    assert a.scenes.keys() == b.scenes.keys()
    for name, s in a.scenes.items():
        assert s == b.scenes[name], name


# --------------------------------------------------------------------------- tables, migrations, round trips

def _migrated_like_the_tables(history) -> None:
    with history.engine.connect() as conn:
        assert compare_metadata(MigrationContext.configure(conn), t.metadata) == []
        assert conn.execute(sa.text("SELECT version_num FROM alembic_version")).scalar() == "0004"


def test_sqlite_tables_are_the_migrations_and_wal(tmp_path):
    db = tmp_path / "sub" / "history.sqlite"
    h = open_history(str(db))
    _migrated_like_the_tables(h)
    with h.engine.connect() as conn:
        assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
        assert conn.exec_driver_sql("PRAGMA busy_timeout").scalar() == 60000
    assert h.images.folder == tmp_path / "sub" / "history.images"
    h.close()
    open_history(str(db)).close()            # opening again migrates nothing and refuses nothing


def test_a_history_of_the_first_revision_is_upgraded(run_report, tmp_path):
    """A database at revision 0001 (as the first version made it, a run in it) gains the accepted
    table and runs.failure when opened, its run intact."""
    from alembic import command
    from alembic.config import Config

    from validation.history import database
    _, folder, _ = run_report
    db = tmp_path / "old.sqlite"
    engine = sa.create_engine(f"sqlite:///{db}")
    with engine.begin() as conn:
        cfg = Config()
        cfg.set_main_option("script_location", str(database.MIGRATIONS))
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, "0001")
        conn.execute(sa.text("INSERT INTO runs (created, recorded, commit_sha, machine_key, machine, versions, "
                             "settings, command, exit_status) VALUES ('2026-01-01T00:00:00+00:00', "
                             "'2026-01-01T00:00:00+00:00', 'abc123', 'k', '{}', '{}', '{}', '[]', 0)"))
    engine.dispose()
    assert "accepted" not in sa.inspect(sa.create_engine(f"sqlite:///{db}")).get_table_names()
    h = open_history(str(db))
    _migrated_like_the_tables(h)
    old = load_run(h, 1)
    assert (old.commit, old.failure, old.scenes) == ("abc123", None, {})
    assert record_run(h, _doc(folder), folder) == 2
    h.close()


def test_a_run_round_trips_through_sqlite(run_report, tmp_path):
    _, folder, _ = run_report
    h = open_history(str(tmp_path / "h.sqlite"))
    first = record_run(h, _doc(folder), folder)
    second = record_run(h, _doc(folder), folder)
    assert (first, second) == (1, 2)
    run, from_folder = load_run(h, second), read_report(folder)
    _same_run(run, from_folder)
    g = run.scenes["tiny-glossy"]
    assert g.renders["native_phong"].samples["total"] == pytest.approx([g.renders["native_phong"].seconds])
    assert g.rungs["native_phong"].noise_free["rel_mse_stderr"] > 0
    assert run.machine_key == _doc(folder)["machine"]["key"] and len(run.machine_key) == 16
    # one file per distinct image, whatever the number of runs, and each reads back as recorded
    digests = {d for s in run.scenes.values() for r in s.renders.values() for d in (r.image, r.stderr) if d}
    assert len(list(h.images.folder.rglob("*.exr"))) == len(digests)
    truth = g.renders["truth"]
    assert (run.image(truth.image) == from_folder.image(truth.image)).all()
    h.close()


def test_postgresql_records_and_compares(run_report, postgres_url, tmp_path, monkeypatch):
    from tests.validation.history.conftest import phong_validate
    _, folder, _ = run_report
    monkeypatch.setenv("PHONG_HISTORY_IMAGES", str(tmp_path / "images"))
    h = open_history(postgres_url)
    assert h.engine.dialect.name == "postgresql" and h.engine.dialect.driver == "psycopg"
    _migrated_like_the_tables(h)
    ids = [record_run(h, _doc(folder), folder) for _ in range(2)]
    _same_run(load_run(h, ids[1]), read_report(folder))
    h.close()
    assert len(list((tmp_path / "images").rglob("*.exr"))) > 0
    status, out, err = phong_validate(["compare", str(ids[0]), str(ids[1]), "--history", postgres_url])
    assert status == 0 and "no regression" in out, err


# --------------------------------------------------------------------------- concurrency and failures

RECORDER = """
import json, sys, time
from pathlib import Path
from validation.history.database import open_history
from validation.history.record import record_run
db, folder, n, ready, go = sys.argv[1], Path(sys.argv[2]), int(sys.argv[3]), Path(sys.argv[4]), Path(sys.argv[5])
doc = json.loads((folder / "metrics.json").read_text())
h = open_history(db)
ready.touch()                             # the history is open: the test may start both at once
while not go.exists():
    time.sleep(0.01)
for i in range(n):
    record_run(h, doc, folder)
"""


def _python(script: str, *args) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-c", script, *map(str, args)], env=env, cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(files: list[Path], procs: list[subprocess.Popen], timeout: float = 120) -> None:
    """Until every file of ``files`` exists; fails at once if a process of ``procs`` has ended
    (with its stderr), or after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not all(f.exists() for f in files):
        for p in procs:
            assert p.poll() is None, p.stderr.read()
        assert time.monotonic() < deadline, f"not ready after {timeout} s: {[str(f) for f in files if not f.exists()]}"
        time.sleep(0.01)


def test_two_recorders_at_once_lose_nothing(run_report, tmp_path):
    _, folder, _ = run_report
    db, go, n = tmp_path / "h.sqlite", tmp_path / "go", 8
    open_history(str(db)).close()
    once = _counts(db)
    ready = [tmp_path / f"ready{i}" for i in range(2)]
    procs = [_python(RECORDER, db, folder, n, r, go) for r in ready]
    _wait_for(ready, procs)                   # both have opened the history and wait
    go.touch()
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    h = open_history(str(db))
    record_run(h, _doc(folder), folder)
    h.close()
    per_run = {k: v - once[k] for k, v in _counts(db).items()}
    assert per_run["runs"] == 2 * n + 1
    one = open_history(str(tmp_path / "one.sqlite"))
    record_run(one, _doc(folder), folder)
    one.close()
    for table, rows in _counts(tmp_path / "one.sqlite").items():
        assert per_run[table] == (2 * n + 1) * rows, table


KILLED = """
import json, sys, time
from pathlib import Path
from validation.history import record
from validation.history.database import open_history
db, folder, inside = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3])
real = record._insert_scene
def first_scene_then_hang(conn, run_id, scene):
    real(conn, run_id, scene)
    inside.touch()                        # the run's row and one scene's rows are written, uncommitted
    time.sleep(120)
record._insert_scene = first_scene_then_hang
record.record_run(open_history(db), json.loads((folder / "metrics.json").read_text()), folder)
"""


def test_a_killed_recorder_leaves_nothing(run_report, tmp_path):
    _, folder, _ = run_report
    db, inside = tmp_path / "h.sqlite", tmp_path / "inside"
    p = _python(KILLED, db, folder, inside)
    _wait_for([inside], [p])
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=30)
    assert set(_counts(db).values()) == {0}
    h = open_history(str(db))
    assert record_run(h, _doc(folder), folder) == 1     # and the history works on
    h.close()


def test_a_recorder_that_fails_part_way_writes_no_row(run_report, tmp_path, monkeypatch):
    from validation.history import record
    _, folder, _ = run_report
    calls = []

    def fails_on_the_second_scene(conn, run_id, scene):
        calls.append(scene.name)
        if len(calls) == 2:
            raise sa.exc.OperationalError("INSERT", {}, sqlite3.OperationalError("disk I/O error"))
        return real(conn, run_id, scene)

    real = record._insert_scene
    monkeypatch.setattr(record, "_insert_scene", fails_on_the_second_scene)
    h = open_history(str(tmp_path / "h.sqlite"))
    with pytest.raises(HistoryError, match="h.sqlite: disk I/O error"):
        record_run(h, _doc(folder), folder)
    h.close()
    assert len(calls) == 2 and set(_counts(tmp_path / "h.sqlite").values()) == {0}


# --------------------------------------------------------------------------- what is not a history

def _foreign(path: Path) -> None:
    with sqlite3.connect(path) as c:
        c.execute("CREATE TABLE customers (id INTEGER PRIMARY KEY, name TEXT)")


def _newer(path: Path) -> None:
    open_history(str(path)).close()
    with sqlite3.connect(path) as c:
        c.execute("UPDATE alembic_version SET version_num = '9999'")


BAD = {
    "corrupt": (lambda p: p.write_bytes(b"this is no database " * 400), "file is not a database"),
    "foreign": (_foreign, "not a phong-validate history (it holds other tables: customers)"),
    "newer": (_newer, "schema revision 9999; this version knows 0001"),
    "folder": (lambda p: p.mkdir(), "is a folder, not a database file"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_what_is_not_a_history_is_refused_in_one_line(case, tmp_path):
    make, text = BAD[case]
    db = tmp_path / "history.sqlite"
    make(db)
    before = _contents(db)
    with pytest.raises(HistoryError) as e:
        open_history(str(db))
    assert str(db) in str(e.value) and text in str(e.value) and "\n" not in str(e.value)
    assert _contents(db) == before            # refused, and left as it was


def _contents(path: Path):
    """What a refusal must leave as it was: a folder's entries, a database's tables (and revision),
    or a file's bytes."""
    if path.is_dir():
        return sorted(path.iterdir())
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as c:
            rows = c.execute("SELECT type, name, sql FROM sqlite_master ORDER BY name").fetchall()
            if any(r[1] == "alembic_version" for r in rows):
                rows += c.execute("SELECT version_num FROM alembic_version").fetchall()
            return rows
    except sqlite3.DatabaseError:
        return path.read_bytes()


def test_an_unreachable_server_is_refused_in_one_line():
    with pytest.raises(HistoryError) as e:
        open_history("postgresql://nobody@127.0.0.1:9/nowhere")
    msg = str(e.value)
    assert msg.startswith("postgresql+psycopg://nobody@127.0.0.1:9/nowhere: ") and "\n" not in msg
    assert "refused" in msg or "connect" in msg
    with pytest.raises(HistoryError, match="no SQLAlchemy driver for nosuchdb"):
        open_history("nosuchdb://somewhere/x")
