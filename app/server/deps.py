"""FastAPI dependencies for shared state: the one place that knows where it lives. The Settings,
the SessionManager, the annotation panel's PanelState and the 3D view's SceneView are kept on
app.state (the last three made in the app's lifespan, main.py); routes declare
`settings: Settings = Depends(get_settings)` and never read app.state themselves, and nothing
reads a module global, so two apps (two tests) never share state.

`sessions_of(app)` is the same lookup for code that holds the app rather than a request (the
in-process benchmark).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from starlette.requests import HTTPConnection

from .settings import Settings

if TYPE_CHECKING:  # pragma: no cover
    from starlette.applications import Starlette

    from panotrack.app.server.panel.panel_state import PanelState
    from panotrack.app.server.sessions.manager import SessionManager
    from panotrack.app.server.view3d.scene_view import SceneView


def get_settings(conn: HTTPConnection) -> Settings:
    return conn.app.state.settings


def sessions_of(app: "Starlette") -> "SessionManager | None":
    """None before the lifespan has started (and after a failed start)."""
    return app.state.sessions


def get_sessions(conn: HTTPConnection) -> "SessionManager | None":
    return sessions_of(conn.app)


def get_panel(conn: HTTPConnection) -> "PanelState":
    return conn.app.state.panel


def get_scene(conn: HTTPConnection) -> "SceneView | None":
    """None when the 3D view is off (`enable_viser=False`) or was refused (viser_adapter.py)."""
    return conn.app.state.scene
