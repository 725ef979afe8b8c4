"""One settings object for the service, read from VDLAB_* environment variables."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict
from sqlalchemy.engine import make_url

if TYPE_CHECKING:
    from sqlalchemy.orm import Session, sessionmaker


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="VDLAB_", env_file=".env", extra="ignore")

    database_url: str = "sqlite:///./vdlab.db"
    secret_key: str | None = Field(default=None, description="HMAC key for seeds; when unset, generated once and kept in the database")
    token_ttl_hours: float = 12.0
    cookie_secure: bool = False  # set true behind HTTPS
    workers: int = Field(default=2, ge=1, le=64, description="simulation worker processes")
    run_wall_time_s: float = Field(default=60.0, gt=0, description="wall-time limit of one run")
    max_sim_duration_s: float = Field(default=120.0, gt=0, description="longest simulated time one run may ask for")
    max_output_points: int = Field(default=2_000_000, gt=0, description="most numbers one run may return")
    max_sweep_values: int = 25
    max_body_bytes: int = 1_000_000
    login_max_failures: int = 5  # per account, within login_window_s
    login_window_s: float = 300.0
    # Per client address, much higher than per account: a classroom shares one NAT address, and one
    # student's typos must not lock out the class (30 students with a few typos each stay far below
    # 200 in five minutes); it still stops one address from guessing across many accounts.
    login_client_max_failures: int = Field(default=200, ge=1)
    page_size_max: int = 200
    # Admission (backend/admission.py): requests worked on at once; the thread pool and the database
    # connection pool are sized from it, so a request let in never waits for either.
    max_concurrent_requests: int = Field(default=16, ge=1, le=256,
                                         description="requests the server works on at once; more wait in a queue")
    request_queue_timeout_s: float = Field(default=10.0, gt=0,
                                           description="longest wait in that queue before a 503 with Retry-After")
    max_queued_requests: int = Field(default=2000, ge=0, description="longer queue: an immediate 503")
    # Clients that hold what they get (issue 20). A body is read before its request takes a slot, under
    # its own time limit (a slow body is a 408 that held no slot); a request head must arrive within
    # http_header_timeout_s of the connection opening or of the previous answer (else the connection is
    # closed), an idle keep-alive connection is closed after http_keep_alive_s. Per client address (a
    # classroom behind one NAT address is one client: the defaults leave room for a class at a deadline).
    request_body_timeout_s: float = Field(default=20.0, gt=0, description="longest time to receive one request body: 408")
    http_header_timeout_s: float = Field(default=10.0, gt=0, description="longest time to receive a request head")
    http_keep_alive_s: float = Field(default=5.0, gt=0, description="idle keep-alive connections are closed after")
    max_connections: int = Field(default=4000, ge=1, description="open connections of the server; more: 503")
    max_connections_per_client: int = Field(default=1000, ge=0,
                                            description="open connections of one client address; more are refused "
                                                        "(429, closed); 0: no limit (behind a reverse proxy)")
    max_queued_per_client: int = Field(default=1000, ge=1,
                                       description="requests of one client address waiting for a slot; more: 503")
    # Fair share of the run workers (backend/executors/embedded.py takes runs from users in turn): one
    # user's unfinished (queued or running) runs; the next is a 429 with Retry-After, nothing stored.
    max_queued_runs_per_user: int = Field(default=50, ge=1, description="one user's queued or running runs")
    # Run execution (backend/executors): the embedded pool by default, the Redis queue when queue_url is set.
    queue_url: str | None = Field(default=None, description="redis://host:port/db: runs go to `vdlab worker` processes")
    queue_name: str = Field(default="vdlab-runs", pattern=r"^[A-Za-z0-9_-]{1,64}$",
                            description="the queue's name: the prefix of its Redis keys")
    queue_retries: int = Field(default=1, ge=0, le=5, description="a run whose process died is run again this often")
    # How soon a lost worker's runs are found (backend/executors/queue_worker.py): its lease lapses
    # queue_lease_s after its last beat (every queue_beat_s), and a maintenance timer of every worker (every
    # queue_maintenance_interval_s, busy or idle) retries or fails the runs it held: within
    # queue_lease_s + queue_maintenance_interval_s of the loss (20 s by default).
    queue_beat_s: float = Field(default=3.0, gt=0, le=60)
    queue_lease_s: float = Field(default=15.0, gt=0, le=600)
    queue_maintenance_interval_s: float = Field(default=5.0, gt=0, le=600)
    # Embedded pools beat here (backend/executors/instances.py); a process starting up fails the active
    # runs of pools whose beat is older than instance_stale_s, never those of a live process.
    instance_heartbeat_s: float = Field(default=5.0, gt=0, le=300)
    instance_stale_s: float = Field(default=30.0, gt=0)


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()


def secret_file_for(database_url: str) -> Path:
    """Where versions before issue 12 kept the generated secret: beside a SQLite file, else the working dir.

    Read once, to move an existing install's secret into the database (backend.secrets_store)."""
    url = make_url(database_url)
    if url.get_backend_name() == "sqlite" and url.database and url.database != ":memory:":
        db = Path(url.database)
        return db.with_name(db.name + ".secret")
    return Path(".vdlab-secret")


def server_secret(settings: Settings, sessionmaker: sessionmaker[Session] | None = None) -> str:
    """VDLAB_SECRET_KEY, else the generated secret stored in the database (one for every process).

    ``sessionmaker`` is the caller's (already migrated) session factory; without one the database
    is migrated and opened here."""
    if settings.secret_key:
        return settings.secret_key
    from backend.db.session import init_database
    from backend.secrets_store import stored_secret

    return stored_secret(sessionmaker or init_database(settings.database_url),
                         secret_file_for(settings.database_url))
