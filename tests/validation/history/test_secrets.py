"""A password in a history's URL stays secret: a real PostgreSQL server whose role must give its
password (scram-sha-256, so a run that lost it could not record), reached by `run` (the URL on its
command line), `history A..B` (the URL in PHONG_VALIDATE_HISTORY, as CI keeps it in a secret) and
`dashboard` (the password as a `password=` query parameter). Then every file written, every row of
every table (each row as text) and everything the commands printed are searched for the
password: no hit; and while the backfill ran, no process's command line carried it, though its
commit's run (seen in /proc) recorded into the server."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
import sqlalchemy as sa

from tests.builders import ROOT
from tests.validation.history.conftest import _as_postgres
from tests.validation.history.test_backfill import RUN, repo  # noqa: F401 - the fixture
from validation.history.database import HISTORY_ENV

PASSWORD = f"Pl4nted{uuid.uuid4().hex[:12]}"


def _psql(server, sql: str) -> None:
    subprocess.run(_as_postgres([str(server["bins"] / "psql"), "-h", str(server["socket"]), "-U", "postgres", "-d",
                                 "postgres", "-v", "ON_ERROR_STOP=1", "-c", sql]),
                   check=True, capture_output=True, timeout=60)


@pytest.fixture
def secret_db(postgres_server):
    """A role that must give PASSWORD (the server's other roles keep trust) and a database it owns:
    {"role", "name", "socket"}."""
    role, name = f"secret_{uuid.uuid4().hex[:8]}", f"history_{uuid.uuid4().hex[:12]}"
    _psql(postgres_server, f"CREATE ROLE {role} LOGIN PASSWORD '{PASSWORD}'")
    _psql(postgres_server, f"CREATE DATABASE {name} OWNER {role}")
    hba = Path(postgres_server["socket"]) / "data" / "pg_hba.conf"
    hba.write_text(f"local all {role} scram-sha-256\n" + hba.read_text())   # the first matching line wins
    subprocess.run(_as_postgres([str(postgres_server["bins"] / "pg_ctl"), "-D", str(hba.parent), "reload"]),
                   check=True, capture_output=True, timeout=60)
    return {"role": role, "name": name, "socket": str(postgres_server["socket"])}


def _url(db, password: str, in_query: bool = False) -> str:
    if in_query:
        return f"postgresql://{db['role']}@/{db['name']}?host={db['socket']}&password={password}"
    return f"postgresql://{db['role']}:{password}@/{db['name']}?host={db['socket']}"


def _env(folder: Path, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", HISTORY_ENV)}
    return env | {"PHONG_CACHE": str(folder / "cache"), "PHONG_HISTORY_IMAGES": str(folder / "images")} | extra


def _validate(args, folder: Path, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "validation", *args], cwd=ROOT, env=_env(folder, **env),
                          capture_output=True, text=True, timeout=600)


def _watched(cmd, folder: Path, **env) -> tuple[subprocess.CompletedProcess, list[str], int]:
    """``cmd`` run to its end while /proc is read every 50 ms: (its result, the command lines that
    carried PASSWORD, how many distinct backfilled runs, ``validation run ... --commit``, were seen)."""
    p = subprocess.Popen(cmd, cwd=ROOT, env=_env(folder, **env), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    leaks, runs = [], set()
    while p.poll() is None:
        for proc in Path("/proc").iterdir():
            if not proc.name.isdigit():
                continue
            try:
                line = (proc / "cmdline").read_bytes()
            except OSError:
                continue
            if PASSWORD.encode() in line:
                leaks.append(line.replace(b"\0", b" ").decode(errors="replace"))
            args = line.split(b"\0")
            if b"validation" in args and b"run" in args and b"--commit" in args:
                runs.add(proc.name)
        time.sleep(0.05)
    out, err = p.communicate()
    return subprocess.CompletedProcess(cmd, p.returncode, out, err), leaks, len(runs)


def test_a_password_in_the_history_url_reaches_no_file_table_output_or_argv(repo, secret_db, tmp_path):  # noqa: F811
    repo, shas = repo
    url, url_in_query = _url(secret_db, PASSWORD), _url(secret_db, PASSWORD, in_query=True)
    outputs = []

    # the server does ask for the password: a wrong one is refused, and not shown either
    wrong = "Wr0ng" + PASSWORD[5:]
    refused = _validate(["dashboard", "--history", _url(secret_db, wrong), "-o", str(tmp_path / "refused")], tmp_path)
    assert refused.returncode == 2 and "password authentication failed" in refused.stderr, refused.stderr
    assert wrong not in refused.stdout + refused.stderr and refused.stderr.count("\n") == 1
    outputs.append(refused)

    # run: the URL on its own command line
    ran = _validate(["run", *RUN, "-o", str(tmp_path / "report"), "--history", url], tmp_path)
    assert ran.returncode in (0, 1), ran.stderr
    assert f"history: recorded run 1 in postgresql+psycopg://{secret_db['role']}:***@/" in ran.stdout
    command = json.loads((tmp_path / "report" / "metrics.json").read_text())["command"]
    assert command[command.index("--history") + 1] == f"postgresql://{secret_db['role']}:***@/{secret_db['name']}" \
                                                      f"?host={secret_db['socket'].replace('/', '%2F')}"
    outputs.append(ran)

    # history A..B: the URL only in PHONG_VALIDATE_HISTORY; the commit's run gets it the same way
    backfilled, leaks, seen = _watched(
        [sys.executable, "-m", "validation", "history", f"{shas['base']}..{shas['base2']}", "--repo", str(repo),
         "--env-dir", str(tmp_path / "envs"), "--logs", str(tmp_path / "logs"), "--branch", "main", *RUN],
        tmp_path, **{HISTORY_ENV: url})
    assert backfilled.returncode == 0, backfilled.stdout + backfilled.stderr
    assert f"[1/1] {shas['base2'][:12]} recorded run 2" in backfilled.stdout
    assert f"recorded into postgresql://{secret_db['role']}:***@/" in backfilled.stdout
    assert leaks == [] and seen >= 1, (leaks, seen)
    outputs.append(backfilled)

    # dashboard: the password as a query parameter
    dash = _validate(["dashboard", "--history", url_in_query, "-o", str(tmp_path / "site"), "--repo", str(repo),
                      "--images", "0"], tmp_path)
    assert dash.returncode == 0, dash.stderr
    doc = json.loads((tmp_path / "site" / "dashboard.json").read_text())
    assert doc["history"].endswith("&password=***") and sorted(doc["runs"]) == ["1", "2"]
    outputs.append(dash)

    # nowhere: the files written (reports, site, logs, environments, caches, images; the repository)
    files = [p for root in (tmp_path, repo) for p in root.rglob("*") if p.is_file() and not p.is_symlink()]
    assert len(files) > 20 and any(p.name.endswith(".log") for p in files)
    assert [p for p in files if PASSWORD.encode() in p.read_bytes()] == []
    # ... every row of every table, as text
    engine = sa.create_engine(url.replace("postgresql://", "postgresql+psycopg://"), poolclass=sa.pool.NullPool)
    try:
        with engine.connect() as conn:
            tables = sa.inspect(conn).get_table_names()
            rows = [r for name in tables for (r,) in conn.execute(sa.text(f'SELECT CAST(t AS text) FROM "{name}" t'))]
            commands = [c for (c,) in conn.execute(sa.text("SELECT command FROM runs ORDER BY id"))]
    finally:
        engine.dispose()
    assert {"runs", "scenes", "renders"} <= set(tables) and len(rows) > 10
    assert [r for r in rows if PASSWORD in r] == []
    assert commands[0] == command and f"{secret_db['role']}:***@" in " ".join(commands[1])   # masked, not dropped
    # ... and what the commands printed
    assert [o.args for o in outputs if PASSWORD in o.stdout + o.stderr] == []


def test_the_history_is_the_option_else_the_environment_s_else_the_default(monkeypatch, tmp_path):
    from tests.validation.history.conftest import phong_validate
    from validation.history.database import history_target
    monkeypatch.delenv(HISTORY_ENV, raising=False)
    assert (history_target(None), history_target(None, "d.sqlite"), history_target("a.sqlite", "d")) == \
        (None, "d.sqlite", "a.sqlite")
    status, out, err = phong_validate(["dashboard", "-o", str(tmp_path / "site")])
    assert (status, err) == (2, "phong-validate: error: dashboard: --history DB is required "
                                "(or set PHONG_VALIDATE_HISTORY)\n") and not (tmp_path / "site").exists()
    monkeypatch.setenv(HISTORY_ENV, "env.sqlite")
    assert (history_target(None), history_target(None, "d.sqlite"), history_target("a.sqlite")) == \
        ("env.sqlite", "env.sqlite", "a.sqlite")
    # a malformed URL's message masks its password too
    status, out, err = phong_validate(["dashboard", "--history", f"nosuchdriver://u:{PASSWORD}@h/db", "-o",
                                       str(tmp_path / "site")])
    assert status == 2 and "--history nosuchdriver://u:***@h/db: " in err and PASSWORD not in out + err, err
