"""Opening a run history: an SQLite file (the embedded default) or a database server by URL.

    history = open_history("reports/history.sqlite")            # a path: SQLite
    history = open_history("postgresql://ci@db.example/phong")   # any SQLAlchemy URL
    with history.transaction() as conn: ...                      # one transaction, all or nothing

A path (anything without ``://``) is an SQLite file, made when missing. It is opened in WAL mode
(readers never wait for the writer) with a busy timeout of BUSY_TIMEOUT_S, and every transaction
starts with ``BEGIN IMMEDIATE``: two processes recording at once take turns, the second waits for
the first's commit, and neither loses a row. ``postgresql://`` means the psycopg (3) driver; any
other SQLAlchemy URL is used as it is.

Opening runs the Alembic migrations shipped in validation/history/migrations up to the newest
revision, inside one transaction (on PostgreSQL under an advisory lock, so that two first runs do
not both create the tables). A file that is not SQLite, a database holding other tables and no
history, one made by a newer version, or a server that cannot be reached raises HistoryError
(``phong-validate`` prints its one line and exits 2).

The target is ``--history`` as given, else the environment variable PHONG_VALIDATE_HISTORY
(:func:`history_target`): CI keeps a server's URL, password included, in a secret, and the backfill
hands it to each commit's run that way, never on a command line. A URL is only ever shown with its
password masked (validation.masking).

Images are kept beside the database (validation.history.images): for ``DIR/NAME.sqlite`` in
``DIR/NAME.images/``; for a server in ``$PHONG_HISTORY_IMAGES``, else the ``history-images``
folder of the cache (validation.store.cache_dir).
"""
from __future__ import annotations

import os
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import sqlalchemy as sa
from alembic import command
from alembic.config import Config
from alembic.script import ScriptDirectory
from sqlalchemy import event

from validation.errors import HistoryError
from validation.history.images import ImageStore
from validation.masking import masked
from validation.store import cache_dir

__all__ = ["History", "open_history", "database_url", "history_target", "HISTORY_ENV", "BUSY_TIMEOUT_S", "MIGRATIONS"]

#: where ``--history`` is read from when it is not given (a CI secret; the backfill's runs)
HISTORY_ENV = "PHONG_VALIDATE_HISTORY"

MIGRATIONS = Path(__file__).parent / "migrations"
BUSY_TIMEOUT_S = 60.0
_PG_LOCK = 0x70686F6E67  # "phong": the advisory lock that serializes migrations on PostgreSQL
#: the tables every revision has (the first one made them): a history without them is another application's
_FIRST_TABLES = {"runs", "scenes", "renders", "timing_samples", "rungs", "checks"}


def history_target(given: str | None, default: str | None = None) -> str | None:
    """The history a command uses: ``--history`` as given, else $PHONG_VALIDATE_HISTORY, else
    ``default`` (None: no history)."""
    return given or os.environ.get(HISTORY_ENV) or default


def database_url(target: str) -> sa.engine.URL:
    """The SQLAlchemy URL of ``--history TARGET`` (module docstring); HistoryError when malformed."""
    target = os.fspath(target)
    if "://" not in target:
        return sa.engine.URL.create("sqlite", database=str(Path(target).expanduser().absolute()))
    try:
        url = sa.engine.make_url(target)
    except sa.exc.ArgumentError as e:
        raise HistoryError(masked(f"--history {target}: not a database URL ({e})")) from None
    if url.drivername == "postgresql":
        url = url.set(drivername="postgresql+psycopg")
    try:
        url.get_dialect()
    except (sa.exc.NoSuchModuleError, ImportError) as e:
        raise HistoryError(f"--history {masked(target)}: no SQLAlchemy driver for {url.drivername} "
                           f"({_reason(e)})") from None
    return url


@dataclass
class History:
    """An open run history: its engine, where it is (for messages) and its image store."""
    engine: sa.engine.Engine
    where: str
    images: ImageStore

    @property
    def is_sqlite(self) -> bool:
        return self.engine.dialect.name == "sqlite"

    @contextmanager
    def transaction(self):
        """A connection inside one transaction: committed when the block ends, rolled back (nothing
        written) when it raises; a database error becomes HistoryError."""
        try:
            with self.engine.begin() as conn:
                yield conn
        except sa.exc.SQLAlchemyError as e:
            raise HistoryError(f"{self.where}: {_reason(e)}") from None

    def close(self) -> None:
        self.engine.dispose()


def _reason(e: BaseException) -> str:
    orig = getattr(e, "orig", None) or e
    text = " ".join(str(orig).split())
    return masked(text[:300])


def _sqlite_engine(url: sa.engine.URL) -> sa.engine.Engine:
    engine = sa.create_engine(url, connect_args={"timeout": BUSY_TIMEOUT_S}, poolclass=sa.pool.NullPool)

    @event.listens_for(engine, "connect")
    def _connect(dbapi_conn, _record):
        dbapi_conn.isolation_level = None       # the driver begins no transaction of its own: _begin does
        cur = dbapi_conn.cursor()
        cur.execute(f"PRAGMA busy_timeout = {int(BUSY_TIMEOUT_S * 1000)}")
        cur.execute("PRAGMA journal_mode = WAL")
        cur.execute("PRAGMA foreign_keys = ON")
        cur.close()

    @event.listens_for(engine, "begin")
    def _begin(conn):
        conn.exec_driver_sql("BEGIN IMMEDIATE")  # take the write lock now: writers queue, never deadlock

    return engine


def _images_folder(url: sa.engine.URL) -> Path:
    if url.get_backend_name() == "sqlite" and url.database not in (None, "", ":memory:"):
        db = Path(url.database)
        return db.with_name(f"{db.stem}.images")
    env = os.environ.get("PHONG_HISTORY_IMAGES")
    return Path(env).expanduser() if env else cache_dir() / "history-images"


def _config(conn) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.attributes["connection"] = conn
    return cfg


def _migrate(conn, where: str) -> None:
    """Bring the tables to the newest revision, refusing a database that is not a history."""
    if conn.dialect.name == "postgresql":
        conn.execute(sa.text("SELECT pg_advisory_xact_lock(:k)"), {"k": _PG_LOCK})
    cfg = _config(conn)
    tables = set(sa.inspect(conn).get_table_names())
    if tables and "alembic_version" not in tables:
        others = ", ".join(sorted(tables)[:5]) + (", ..." if len(tables) > 5 else "")
        raise HistoryError(f"{where}: not a phong-validate history (it holds other tables: {others})")
    if "alembic_version" in tables:
        known = {s.revision for s in ScriptDirectory.from_config(cfg).walk_revisions()}
        have = {r for (r,) in conn.execute(sa.text("SELECT version_num FROM alembic_version"))}
        if not have or not have <= known:
            raise HistoryError(f"{where}: a history of another version or application "
                               f"(schema revision {', '.join(sorted(have)) or 'none'}; this version knows "
                               f"{', '.join(sorted(known))})")
        if not _FIRST_TABLES <= tables:
            raise HistoryError(f"{where}: not a phong-validate history (its alembic_version belongs to "
                               f"another application)")
    command.upgrade(cfg, "head")


def open_history(target: str) -> History:
    """The history at ``target`` (a path or a URL), its tables created or upgraded (module docstring)."""
    target = os.fspath(target)
    url = database_url(target)
    where = target if "://" not in target else masked(url.render_as_string(hide_password=True))
    if url.get_backend_name() == "sqlite" and url.database not in (None, "", ":memory:"):
        db = Path(url.database)
        if db.is_dir():
            raise HistoryError(f"{where}: is a folder, not a database file")
        if not db.parent.is_dir():
            try:
                db.parent.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise HistoryError(f"{where}: cannot make its folder ({e.strerror or e})") from None
        engine = _sqlite_engine(url)
    else:
        try:
            engine = sa.create_engine(url, poolclass=sa.pool.NullPool)
        except (sa.exc.ArgumentError, ImportError) as e:
            raise HistoryError(f"{where}: cannot use this database ({_reason(e)})") from None
    history = History(engine, where, ImageStore(_images_folder(url)))
    try:
        with history.transaction() as conn:
            _migrate(conn, where)
    except HistoryError:
        engine.dispose()
        raise
    except Exception as e:  # noqa: BLE001 - a driver's own errors (psycopg.OperationalError...) or alembic's
        engine.dispose()
        raise HistoryError(f"{where}: {_reason(e)}") from None
    return history
