"""`create_app(settings) -> FastAPI`: the one app `panotrack serve` runs under uvicorn
(`uvicorn_config(app)`: how, for `serve` and its benchmark alike).

Composition only (FastAPI "bigger applications"): routers per resource, shared state on
`app.state` read through the dependencies in `deps.py`, settings from `settings.py`.

    /                 web_static/index.html (the viewer page), /annotate.html (the panel)
    /api/...          sessions REST API (sessions_api), annotations (annotations_api, panel's),
                      robot outputs and the ROS 2 bag export (robot_api)
    /ws/tracks        JSON WebSocket of frame results (stream_api)
    /viser/           the viser client, its WebSocket proxied at /viser/ws (same origin)
    /docs             OpenAPI docs (Swagger UI from the fastapi-offline package: nothing from the internet)
"""
from __future__ import annotations

import json
import importlib.resources
import logging
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles
from fastapi_offline import FastAPIOffline

from panotrack.pipeline.errors import PanotrackError

from panotrack.app.server.api_models import guard_errors
from panotrack.app.server.security.auth import TokenMiddleware, redact_token_in_access_log
from panotrack.app.server.security.guard import RequestGuard
from panotrack.app.server.security.paths import DataFileNotFound, PathNotAllowed, resolve_data_path  # noqa: F401  (the one safe resolver)
from panotrack.app.server.view3d.viser_adapter import ViserUnsupported
from .settings import Settings

log = logging.getLogger("panotrack.server")

# the pages as package data: the same folder from a checkout (editable install) or a wheel
WEB_STATIC = Path(str(importlib.resources.files("panotrack.web_static")))


def create_app(settings: Settings | None = None, processor_factory=None) -> FastAPI:
    """processor_factory: (strategy, params) -> processor; default pipeline.runner.TrackingPipeline."""
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        from panotrack.app.server.panel.annotation_store import AnnotationStore
        from .heap import tune_heap
        from panotrack.app.server.panel.panel_state import PanelState
        from panotrack.app.server.sessions.manager import SessionManager

        tune_heap()  # before the first session's threads: flat memory across sessions (heap.py)
        scene = None
        if settings.enable_viser:
            from panotrack.app.server.view3d.scene_view import SceneView

            try:
                scene = SceneView(settings)
            except ViserUnsupported as exc:  # fails closed: no 3D view rather than an open port
                log.warning("3D view disabled: %s", exc)
        app.state.scene = scene
        app.state.sessions = SessionManager(settings, scene, processor_factory)
        # the panel annotates the data folders' videos and those the sessions play
        app.state.panel = PanelState(AnnotationStore(settings.annotations_dir), app.state.sessions)
        from panotrack.app.server.robot.robot_outputs import close_sinks, start_sinks

        app.state.sessions.sinks = start_sinks(settings)  # Foxglove, rosbridge: before the first frame
        try:
            if settings.open_default_session:
                app.state.sessions.open_startup_session()
            yield
        finally:
            app.state.panel.close()  # the panel's tracking jobs and open videos
            app.state.sessions.close_all()
            close_sinks(app.state.sessions.sinks)
            if scene is not None:
                scene.stop()

    # FastAPI's own /docs page loads Swagger UI from a CDN, blank on a robot's network; these
    # assets ship in the package
    app = FastAPIOffline(
        title="panotrack server",
        version="0.1.0",
        description="Runs the people tracker on recorded or live 360° video; REST API for sessions, "
        "a JSON WebSocket of frame results (/ws/tracks) and a 3D viser view (/viser/).",
        lifespan=lifespan,
    )
    app.openapi = lambda: _openapi(app)
    app.state.settings = settings
    app.state.sessions = None
    app.state.scene = None
    app.state.panel = None

    @app.exception_handler(PanotrackError)
    async def user_error(request: Request, exc: PanotrackError) -> JSONResponse:
        """A user's mistake: a 4xx with the one-line message, never a 500."""
        code = 403 if isinstance(exc, PathNotAllowed) else 404 if isinstance(exc, DataFileNotFound) else 400
        return JSONResponse({"detail": str(exc), "request_id": request.scope.get("state", {}).get("request_id")},
                            status_code=code)

    @app.exception_handler(ViserUnsupported)
    async def viser_unsupported(request: Request, exc: ViserUnsupported) -> JSONResponse:
        """An export that needs a viser server, on a viser release the adapter does not know."""
        return JSONResponse({"detail": f"3D view unavailable: {exc}",
                             "request_id": request.scope.get("state", {}).get("request_id")}, status_code=503)

    @app.exception_handler(RequestValidationError)
    async def invalid_request(request: Request, exc: RequestValidationError) -> JSONResponse:
        """FastAPI's 422, with each offending input echoed only when it is JSON (a NaN the client
        sent would make the answer itself unencodable) and a one-line summary naming the fields."""
        errors = [_plain_error(e) for e in exc.errors()]
        summary = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in errors[:5])
        return JSONResponse({"detail": errors, "summary": summary,
                             "request_id": request.scope.get("state", {}).get("request_id")}, status_code=422)

    from panotrack.app.server.panel import annotations_api
    from panotrack.app.server.robot import robot_api
    from panotrack.app.server.sessions import sessions_api, stream_api
    from panotrack.app.server.view3d import viser_proxy

    for router in (sessions_api.router, annotations_api.router, robot_api.router):
        app.include_router(router, prefix="/api", responses=guard_errors())
    app.include_router(stream_api.router)
    app.include_router(viser_proxy.router)

    if settings.token:
        app.add_middleware(TokenMiddleware, token=settings.token)
    app.add_middleware(RequestGuard, settings=settings)  # last added = outermost: before the token
    if WEB_STATIC.is_dir():
        # last: the static mount at "/" only answers what no router did
        app.mount("/", StaticFiles(directory=WEB_STATIC, html=True), name="web_static")
    return app


def _openapi(app: FastAPI) -> dict:
    """FastAPI's schema, with the 422 answer as this app gives it: `detail` is the list of field
    errors (a body or query the models refuse) or one line naming the field (a route's own check)."""
    if app.openapi_schema is None:
        from fastapi.openapi.utils import get_openapi

        schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
        err = schema.get("components", {}).get("schemas", {}).get("HTTPValidationError")
        if err is not None:
            err["properties"]["detail"] = {"anyOf": [err["properties"]["detail"], {"type": "string"}]}
            err["properties"]["summary"] = {"type": "string"}
            err["properties"]["request_id"] = {"type": ["string", "null"]}
        app.openapi_schema = schema
    return app.openapi_schema


def _plain_error(e: dict) -> dict:
    out = {"loc": list(e.get("loc", ())), "msg": str(e.get("msg", "")), "type": str(e.get("type", ""))}
    if "input" in e:
        try:
            json.dumps(e["input"], allow_nan=False)
            text = json.dumps(e["input"])
            out["input"] = e["input"] if len(text) <= 200 else text[:200] + "..."
        except (TypeError, ValueError):
            out["input"] = repr(e["input"])[:200]
    return out


def uvicorn_config(app: FastAPI, log_level: str = "info"):
    """The uvicorn settings `serve` runs the app with (and `bench-server` measures)."""
    import uvicorn

    settings = getattr(app.state, "settings", None)
    config = uvicorn.Config(app, log_level=log_level, lifespan="on", timeout_graceful_shutdown=3,
                            ws_ping_interval=20, ws_ping_timeout=20,
                            ws_per_message_deflate=bool(getattr(settings, "ws_compression", False)))
    redact_token_in_access_log()  # after Config: it (re)configures uvicorn's loggers
    return config
