"""The run-time parameters a session accepts, with their defaults and a one-line description each,
read from pipeline/config.py itself (its comments are the documentation: one place, never a copy).

A field's description is the comment at the end of its line, else the comment lines right above
it (a block that explains the field below it). `GET /api/info` serves the catalogue; the live
view lists it under the parameter box.
"""
from __future__ import annotations

import dataclasses
import inspect
import io
import tokenize
from functools import lru_cache

from panotrack.pipeline.config import PanotrackConfig

from panotrack.pipeline.config import literal_names, tunable_params
from panotrack.pipeline.param_ranges import ranges_of


def field_comments(cls) -> dict[str, str]:
    """field name -> its comment, for one config dataclass (see the module docstring)."""
    source = inspect.getsource(cls)
    out: dict[str, str] = {}
    above: list[str] = []
    pending: str | None = None  # the field whose line is being read
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            text = tok.string.lstrip("#").strip()
            if text.startswith("---"):
                continue  # a section divider, not a description
            if pending is not None:
                out[pending] = text
            else:
                above.append(text)
        elif tok.type == tokenize.NAME and tok.start[1] == 4 and pending is None and tok.string not in out:
            pending = tok.string  # a name at the class body's indent starts a field line
        elif tok.type == tokenize.NEWLINE:
            if pending is not None and pending not in out and above:
                out[pending] = " ".join(above)
            pending, above = None, []
        elif tok.type == tokenize.NL and pending is None and not above:
            above = []
    return out


@lru_cache(maxsize=1)
def param_catalogue() -> tuple[dict, ...]:
    """[{name, section, default, type, description, range}] for every name tunable_params accepts
    (plain names, and the dotted form only where a plain name is ambiguous), sorted by name."""
    cfg = PanotrackConfig()
    names = tunable_params(cfg)
    comments = {f.name: field_comments(type(getattr(cfg, f.name))) for f in dataclasses.fields(cfg)}
    plain = {field for _, field in names.values() if field in names}
    out = []
    for name, (sec, field) in sorted(names.items()):
        if "." in name and field in plain:
            continue  # the short form is listed; both are accepted
        value = getattr(getattr(cfg, sec), field)
        cls = type(getattr(cfg, sec))
        spec, names_allowed = ranges_of(cls).get(field), literal_names(cls, field)
        out.append({
            "name": name, "section": sec, "default": value, "type": type(value).__name__,
            "description": comments[sec].get(field, ""),
            # what the value may be (pipeline/config.py's declare_ranges, or the field's names)
            "range": " | ".join(map(repr, names_allowed)) if names_allowed else spec.describe() if hasattr(spec, "describe")
            else "true or false" if isinstance(value, bool) else "",
        })
    return tuple(out)

