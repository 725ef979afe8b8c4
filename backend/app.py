"""The FastAPI application: routers under /api/v1, the static frontend at /."""

from __future__ import annotations

import gc
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Literal

import anyio.to_thread
from fastapi import Depends, FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel

from backend import errors
from backend.admission import AdmissionGate, Gate
from backend.api import analytics, assignments, auth, courses, labs, lti, model_documents, runs, users
from backend.api.nul_guard import refuse_nul_characters
from backend.config import Settings, get_settings, server_secret
from backend.db.session import init_database
from backend.reference_pool import pool_for, serve_from
from backend.request_body import ReadBodyFirst

FRONTEND_DIR = Path(__file__).resolve().parent.parent / "frontend"


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        from backend.runs import RunService

        size_thread_pool(settings.max_concurrent_requests)
        # Import every lab (numpy, scipy, python-control...) and build the unit registry before the
        # first request: they take seconds, and the first requests of a class arriving together
        # would otherwise wait for them, holding their admission slots (or each build a registry).
        import labs
        from backend import grading

        await anyio.to_thread.run_sync(labs.registry)
        await anyio.to_thread.run_sync(grading.ureg)
        app.state.runner = RunService(settings, app.state.sessionmaker)
        if getattr(app.state, "freeze_gc_after_start", False):
            # A server process (vdlab serve): what is loaded now lives as long as the process, so the
            # garbage collector's full collections need not walk it. Not in a process that creates
            # many apps (the tests): frozen objects are never collected.
            gc.collect()
            gc.freeze()
        if getattr(app.state, "lti_send_in_background", True):
            from backend.lti import services as lti_services

            # LTI scores another (stopped) process queued or was retrying: delivered from here
            await anyio.to_thread.run_sync(lti_services.resume_pending, app.state, app.state.sessionmaker)
        try:
            yield
        finally:
            app.state.runner.shutdown()

    app = FastAPI(
        title="vdlab",
        version="0.1.0",
        description="Virtual vehicle-dynamics labs: per-student parameter sets, simulation runs, graded answers.",
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.sessionmaker = init_database(settings.database_url, settings.max_concurrent_requests)
    app.state.secret = server_secret(settings, app.state.sessionmaker)  # in the database: one for every process
    serve_from(pool_for(settings.workers))  # parameter draws and reference answers; processes start at the first
    errors.install(app)

    app.state.admission = Gate(settings.max_concurrent_requests, settings.request_queue_timeout_s,
                               settings.max_queued_requests, settings.max_queued_per_client)
    app.add_middleware(AdmissionGate, gate=app.state.admission)
    # Outermost: the body is received (size-limited, within its own timeout) before a slot is taken.
    app.add_middleware(ReadBodyFirst, max_bytes=settings.max_body_bytes, timeout_s=settings.request_body_timeout_s)

    for module in (auth, users, labs, runs, courses, assignments, model_documents, analytics, lti):
        # NUL in any text is a 422 naming the field (PostgreSQL cannot store it: backend/api/nul_guard.py)
        app.include_router(module.router, prefix="/api/v1", dependencies=[Depends(refuse_nul_characters)])

    @app.get("/api/v1/health", tags=["meta"], response_model=HealthOut, summary="Liveness check (no sign-in)")
    def health() -> HealthOut:
        return HealthOut(status="ok")

    mount_frontend(app)
    return app


# Threads beyond the admitted requests: file reads of the static frontend, the occasional
# run_in_threadpool of an async route, an exit hop (FastAPI runs those on their own limiter).
SPARE_THREADS = 8


def size_thread_pool(concurrent_requests: int) -> None:
    """At least one AnyIO worker thread per admitted request (see backend.admission)."""
    limiter = anyio.to_thread.current_default_thread_limiter()
    limiter.total_tokens = max(limiter.total_tokens, concurrent_requests + SPARE_THREADS)


class HealthOut(BaseModel):
    status: Literal["ok"]


def mount_frontend(app: FastAPI) -> None:
    import plotly

    plotly_js = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    def plotly_bundle() -> FileResponse:
        # Served from the installed plotly package: no CDN, works in a closed school network.
        return FileResponse(plotly_js, media_type="text/javascript")

    if FRONTEND_DIR.exists():
        app.mount("/", StaticFiles(directory=FRONTEND_DIR, html=True), name="frontend")
