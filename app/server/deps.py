"""FastAPI dependencies for shared state: the Settings and the SessionManager live on app.state.

Routers declare `settings: Settings = Depends(get_settings)`; nothing reads a module global, so
two apps (two tests) never share state.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from starlette.requests import HTTPConnection

from .settings import Settings

if TYPE_CHECKING:  # pragma: no cover
    from .sessions import SessionManager


def get_settings(conn: HTTPConnection) -> Settings:
    return conn.app.state.settings


def get_sessions(conn: HTTPConnection) -> "SessionManager":
    return conn.app.state.sessions
