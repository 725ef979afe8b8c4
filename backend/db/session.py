"""Engine, sessions and migrations. Every CLI command and the server call :func:`init_database`."""

from __future__ import annotations

import re
import threading
from collections import OrderedDict
from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import URL, make_url
from sqlalchemy.orm import Session, sessionmaker

MIGRATIONS_DIR = Path(__file__).with_name("migrations")
_SQLITE_WRITE = re.compile(r"\s*(INSERT|UPDATE|DELETE|REPLACE|SAVEPOINT|CREATE|DROP|ALTER)\b", re.IGNORECASE)


# Connections beyond the admitted requests (backend.admission): the run dispatcher thread, start-up
# and shutdown work, a CLI command sharing the engine.
SPARE_CONNECTIONS = 4


def pool_options(concurrent_requests: int | None) -> dict:
    """Pool size for ``concurrent_requests`` admitted requests, each holding at most one connection.

    With at least that many connections no admitted request ever waits for one (the wait that,
    together with the thread pool, deadlocked the server in issue 8); the timeout is short because a
    wait here now means a bug, not load.
    """
    if concurrent_requests is None:
        return {}
    return {"pool_size": concurrent_requests + SPARE_CONNECTIONS, "max_overflow": SPARE_CONNECTIONS,
            "pool_timeout": 10}


def normalise_url(database_url: str | URL) -> URL:
    """The URL with its driver: a plain ``postgresql://`` (or ``postgres://``) URL means psycopg 3.

    SQLAlchemy's default PostgreSQL driver is psycopg2, which vdlab does not install; users should not
    need to know the driver's name.
    """
    url = make_url(database_url)
    if url.drivername in ("postgresql", "postgres"):
        url = url.set(drivername="postgresql+psycopg")
    return url


def make_engine(database_url: str, concurrent_requests: int | None = None) -> Engine:
    url = normalise_url(database_url)
    if url.get_backend_name() == "postgresql":
        # pre_ping: a connection the server closed (restart, idle timeout, failover) is replaced before
        # use instead of failing a request. READ COMMITTED is PostgreSQL's default, said here because the
        # race protection (row locks with FOR UPDATE, unique keys) is written for it.
        # connect_timeout: an unreachable server fails a start or a request within seconds, not after the
        # operating system's TCP timeout (minutes); application_name shows vdlab in pg_stat_activity.
        # Either may be set in the URL's query instead (?connect_timeout=30), which wins.
        connect_args = {k: v for k, v in {"connect_timeout": 10, "application_name": "vdlab"}.items()
                        if k not in url.query}
        return create_engine(url, pool_pre_ping=True, isolation_level="READ COMMITTED", connect_args=connect_args,
                             **pool_options(concurrent_requests))
    if url.get_backend_name() != "sqlite":
        return create_engine(url, pool_pre_ping=True, **pool_options(concurrent_requests))
    if url.database and url.database != ":memory:":
        Path(url.database).parent.mkdir(parents=True, exist_ok=True)
    options = pool_options(concurrent_requests) if url.database and url.database != ":memory:" else {}
    engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": 30}, **options)

    @event.listens_for(engine, "connect")
    def _sqlite_pragmas(dbapi_connection, _record) -> None:  # noqa: ANN001
        # The driver's own transaction control off: it began a transaction only before INSERT/UPDATE/
        # DELETE, so a SAVEPOINT opened before the first write was the outermost statement -- releasing
        # it committed, and a later rollback kept the row. SQLAlchemy's SQLite dialect docs
        # ("Serializable isolation / Savepoints / Transactional DDL") have SQLAlchemy emit the BEGIN
        # itself instead; see _sqlite_begin_before_writing for when.
        dbapi_connection.isolation_level = None
        cur = dbapi_connection.cursor()
        if url.database and url.database != ":memory:":
            cur.execute("PRAGMA journal_mode=WAL")
        cur.execute("PRAGMA foreign_keys=ON")
        cur.execute("PRAGMA busy_timeout=30000")
        cur.execute("PRAGMA synchronous=NORMAL")
        cur.close()

    @event.listens_for(engine, "before_cursor_execute")
    def _sqlite_begin_before_writing(conn, cursor, statement, _parameters, _context, _executemany) -> None:  # noqa: ANN001
        # SQLAlchemy's transaction begins on SQLite with its first write -- INSERT/UPDATE/DELETE, a
        # SAVEPOINT or DDL -- as BEGIN IMMEDIATE (the write lock, waiting up to the busy timeout), so a
        # SAVEPOINT always nests in a real transaction and COMMIT/ROLLBACK cover everything written.
        # Not at the transaction's first SELECT (the dialect docs' "begin" event): a transaction that
        # had read could not take the write lock later once another connection (the heartbeat, a
        # classmate's submission) had committed in between -- "database is locked" at once, without
        # waiting -- and an IMMEDIATE BEGIN there would hold the lock through a request's reads and the
        # LTI score sender's network calls (the LMS's own request for the tool's keys then waits on it).
        if conn.in_transaction() and not cursor.connection.in_transaction and _SQLITE_WRITE.match(statement):
            cursor.execute("BEGIN IMMEDIATE")

    return engine


def alembic_config(database_url: str) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    cfg.set_main_option("sqlalchemy.url", database_url.replace("%", "%%"))
    return cfg


def migrate(database_url: str) -> None:
    """Apply every pending migration (a new database is created at the latest revision)."""
    command.upgrade(alembic_config(database_url), "head")


# One engine (one pool) per URL and pool size, shared by the app and CLI code in a process. A process
# normally uses one or two; tests use one database each, so the oldest beyond the bound is disposed (its
# pooled connections closed; an engine still referenced reconnects on its next use).
MAX_ENGINES = 8
_engines: OrderedDict[tuple[str, int | None], Engine] = OrderedDict()
_engines_lock = threading.Lock()


def engine_for(database_url: str, concurrent_requests: int | None = None) -> Engine:
    key = (database_url, concurrent_requests)
    with _engines_lock:
        engine = _engines.get(key)
        if engine is not None:
            _engines.move_to_end(key)
            return engine
        engine = _engines[key] = make_engine(database_url, concurrent_requests)
        evicted = [_engines.popitem(last=False)[1] for _ in range(len(_engines) - MAX_ENGINES)]
    for old in evicted:
        old.dispose()
    return engine


def dispose_engines(database_url: str | None = None) -> None:
    """Close the pooled connections of the engines for ``database_url`` (every engine when None).

    Before a database is dropped, and at a process's end, so no connection is left to the garbage
    collector (psycopg warns about a connection deleted while open).
    """
    with _engines_lock:
        keys = [key for key in _engines if database_url is None or key[0] == database_url]
        engines = [_engines.pop(key) for key in keys]
    for engine in engines:
        engine.dispose()


def session_factory(database_url: str, concurrent_requests: int | None = None) -> sessionmaker[Session]:
    return sessionmaker(bind=engine_for(database_url, concurrent_requests), expire_on_commit=False)


def init_database(database_url: str, concurrent_requests: int | None = None) -> sessionmaker[Session]:
    """Migrate, then a session factory; ``concurrent_requests`` sizes the pool for a server."""
    migrate(database_url)
    return session_factory(database_url, concurrent_requests)
