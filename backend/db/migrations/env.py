"""Alembic environment: migrations run against the URL the caller configured."""

from alembic import context
from sqlalchemy import text

from backend.db.session import make_engine
from backend.db.tables import Base

config = context.config
MIGRATION_LOCK_KEY = 0x7664_6C61_6231  # "vdlab1": one advisory-lock key for vdlab's migrations
target_metadata = Base.metadata


def run_migrations() -> None:
    url = config.get_main_option("sqlalchemy.url")
    engine = make_engine(url)
    with engine.connect() as connection:
        # transactional_ddl: on SQLite, too, every pending migration runs in ONE transaction (alembic's
        # default there is one per migration), so the lock below is held until all of them are done.
        context.configure(connection=connection, target_metadata=target_metadata, render_as_batch=True,
                          transactional_ddl=True)
        with context.begin_transaction():
            # Two processes starting at once on an empty database (web processes, `vdlab worker`)
            # would both create the tables and one would fail on a duplicate. Each takes the database's
            # own lock first and holds it to the end of the migration's transaction (DDL is
            # transactional on both); the later one then reads the version the first one committed
            # and has nothing to do.
            if connection.dialect.name == "postgresql":
                connection.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": MIGRATION_LOCK_KEY})
            elif connection.dialect.name == "sqlite":
                # pysqlite starts no transaction before DDL by itself (each CREATE TABLE would commit
                # alone): take the write lock now, waiting up to the busy timeout for another writer.
                connection.exec_driver_sql("BEGIN IMMEDIATE")
            context.run_migrations()
    engine.dispose()


run_migrations()
