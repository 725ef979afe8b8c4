"""Engine, sessions and migrations. Every CLI command and the server call :func:`init_database`."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

MIGRATIONS_DIR = Path(__file__).with_name("migrations")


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


def make_engine(database_url: str, concurrent_requests: int | None = None) -> Engine:
    url = make_url(database_url)
    if url.get_backend_name() != "sqlite":
        return create_engine(url, pool_pre_ping=True, **pool_options(concurrent_requests))
    if url.database and url.database != ":memory:":
        Path(url.database).parent.mkdir(parents=True, exist_ok=True)
    options = pool_options(concurrent_requests) if url.database and url.database != ":memory:" else {}
    engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": 30}, **options)

    @event.listens_for(engine, "connect")
    def _sqlite_pragmas(dbapi_connection, _record) -> None:  # noqa: ANN001
        cur = dbapi_connection.cursor()
        if url.database and url.database != ":memory:":
            cur.execute("PRAGMA journal_mode=WAL")
        cur.execute("PRAGMA foreign_keys=ON")
        cur.execute("PRAGMA busy_timeout=30000")
        cur.execute("PRAGMA synchronous=NORMAL")
        cur.close()

    return engine


def alembic_config(database_url: str) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    cfg.set_main_option("sqlalchemy.url", database_url.replace("%", "%%"))
    return cfg


def migrate(database_url: str) -> None:
    """Apply every pending migration (a new database is created at the latest revision)."""
    command.upgrade(alembic_config(database_url), "head")


@lru_cache(maxsize=8)
def engine_for(database_url: str, concurrent_requests: int | None = None) -> Engine:
    return make_engine(database_url, concurrent_requests)


def session_factory(database_url: str, concurrent_requests: int | None = None) -> sessionmaker[Session]:
    return sessionmaker(bind=engine_for(database_url, concurrent_requests), expire_on_commit=False)


def init_database(database_url: str, concurrent_requests: int | None = None) -> sessionmaker[Session]:
    """Migrate, then a session factory; ``concurrent_requests`` sizes the pool for a server."""
    migrate(database_url)
    return session_factory(database_url, concurrent_requests)
