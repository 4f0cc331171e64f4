"""What every room's response models share: their two bases, and the error answers (4xx, 503)
with the `responses=` table a route declares them with.

- `Closed`: an answer the server assembles itself (session info, listings, job state): exactly
  these fields (`additionalProperties: false`). FastAPI checks every such answer against its model,
  so a route that drifts from its schema fails loudly (a logged 500, which the API fuzz test and
  the route tests catch) instead of changing what clients read.
- `Open`: a document whose contract allows more fields than it names (a tracks JSONL line, an
  annotation document, the scorer's report; DESIGN.md "Extra fields are fine"). Those routes hand
  the document on as it is (`JSONResponse`); the model is its schema, which the fuzz test checks
  the answers against.

Field order is the order the routes have always written their JSON in.
"""
from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class Closed(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Open(BaseModel):
    model_config = ConfigDict(extra="allow")


class ErrorBody(Closed):
    """A refusal: one line saying what was wrong (naming the field, file or session)."""

    detail: str
    request_id: str | None = None  # present when the app's own handlers answer (the guard, user errors)


# what any /api route may answer before it runs (security/guard.py, security/auth.py)
GUARD_ERRORS = {
    400: "the Host header is not a name this server answers to",
    401: "a token is required (`serve --token`) and none or a wrong one was given",
    403: "a change or a WebSocket from another origin; a path outside the data folders",
    413: "the body is over the size limit",
    415: "a body that is not application/json",
}

ERROR_DESCRIPTIONS = {
    400: "a bad name or value",
    403: "a path outside the data folders",
    404: "no such session, video, frame or file",
    413: "the body is over the size limit",
    503: "the 3D view is unavailable on this viser release (view3d/viser_adapter.py)",
}


def errors(*codes: int, **described: str) -> dict[int, dict]:
    """The `responses=` entries of these status codes, each an ErrorBody; `described` adds codes
    with a description of their own (`errors(404, c409="...")`). Never 422: FastAPI declares it on
    every route with parameters (HTTPValidationError, as main.py's handler answers it)."""
    table = {code: ERROR_DESCRIPTIONS[code] for code in codes}
    table.update({int(key.removeprefix("c")): text for key, text in described.items()})
    return {code: {"model": ErrorBody, "description": text} for code, text in table.items()}


def guard_errors() -> dict[int, dict]:
    return {code: {"model": ErrorBody, "description": text} for code, text in GUARD_ERRORS.items()}


def media(media_type: str, description: str) -> dict[int, dict]:
    """The 200 entry of a route whose answer is not JSON: its media type (bytes, or text for text/*)."""
    schema = {"type": "string"} if media_type.startswith("text/") else {"type": "string", "format": "binary"}
    return {200: {"description": description, "content": {media_type: {"schema": schema}}}}
