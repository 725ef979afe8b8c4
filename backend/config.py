"""One settings object for the service, read from VDLAB_* environment variables."""

from __future__ import annotations

import secrets
from functools import lru_cache
from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict
from sqlalchemy.engine import make_url


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="VDLAB_", env_file=".env", extra="ignore")

    database_url: str = "sqlite:///./vdlab.db"
    secret_key: str | None = Field(default=None, description="HMAC key for seeds; generated and kept beside the database when unset")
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


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    return Settings()


def secret_file_for(database_url: str) -> Path:
    """Where the generated server secret lives: beside a SQLite file, else in the working dir."""
    url = make_url(database_url)
    if url.get_backend_name() == "sqlite" and url.database and url.database != ":memory:":
        db = Path(url.database)
        return db.with_name(db.name + ".secret")
    return Path(".vdlab-secret")


def server_secret(settings: Settings) -> str:
    """The configured secret, or the one generated on first start and kept beside the database."""
    if settings.secret_key:
        return settings.secret_key
    path = secret_file_for(settings.database_url)
    if path.exists():
        return path.read_text().strip()
    path.parent.mkdir(parents=True, exist_ok=True)
    value = secrets.token_hex(32)
    path.write_text(value + "\n")
    path.chmod(0o600)
    return value
