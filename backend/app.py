"""The FastAPI application: routers under /api/v1, the static frontend at /."""

from __future__ import annotations

from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

from backend import errors
from backend.api import assignments, auth, courses, labs, runs, users
from backend.config import Settings, get_settings, server_secret
from backend.db.session import init_database

FRONTEND_DIR = Path(__file__).resolve().parent.parent / "frontend"


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        from backend.runs import RunService

        app.state.runner = RunService(settings, app.state.sessionmaker)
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
    app.state.secret = server_secret(settings)
    app.state.sessionmaker = init_database(settings.database_url)
    errors.install(app)

    @app.middleware("http")
    async def limit_body_size(request: Request, call_next):
        length = request.headers.get("content-length")
        if length and length.isdigit() and int(length) > settings.max_body_bytes:
            return errors.body(413, "too_large", f"request body over {settings.max_body_bytes} bytes")
        return await call_next(request)

    for module in (auth, users, labs, runs, courses, assignments):
        app.include_router(module.router, prefix="/api/v1")

    @app.get("/api/v1/health", tags=["meta"])
    def health() -> dict:
        return {"status": "ok"}

    mount_frontend(app)
    return app


def mount_frontend(app: FastAPI) -> None:
    import plotly

    plotly_js = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    def plotly_bundle() -> FileResponse:
        # Served from the installed plotly package: no CDN, works in a closed school network.
        return FileResponse(plotly_js, media_type="text/javascript")

    if FRONTEND_DIR.exists():
        app.mount("/", StaticFiles(directory=FRONTEND_DIR, html=True), name="frontend")
