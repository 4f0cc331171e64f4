"""FastAPI dependencies for shared state: the Settings, the SessionManager and the annotation
panel's PanelState live on app.state (the latter two made in the app's lifespan).

Routers declare `settings: Settings = Depends(get_settings)`; nothing reads a module global, so
two apps (two tests) never share state.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from starlette.requests import HTTPConnection

from .settings import Settings

if TYPE_CHECKING:  # pragma: no cover
    from panotrack.app.server.panel.annotations_api import PanelState
    from panotrack.app.server.sessions.manager import SessionManager


def get_settings(conn: HTTPConnection) -> Settings:
    return conn.app.state.settings


def get_sessions(conn: HTTPConnection) -> "SessionManager":
    return conn.app.state.sessions


def get_panel(conn: HTTPConnection) -> "PanelState":
    return conn.app.state.panel
