"""File names in HTTP headers (RFC 6266 / RFC 5987): any name, never a broken header.

A header can carry only Latin-1 and no CR/LF (a name with them would end the header and reset the
connection), so `Content-Disposition` gives an ASCII fallback in `filename=` and the exact name,
UTF-8 and percent-encoded, in `filename*=` (which every current browser prefers).
"""
from __future__ import annotations

from urllib.parse import quote


def ascii_fallback(name: str) -> str:
    """Printable ASCII with `"` and `\\` replaced: safe inside a quoted header value."""
    out = "".join(c if 32 <= ord(c) < 127 and c not in '"\\' else "_" for c in name)
    return out.strip() or "download"


def content_disposition(filename: str, kind: str = "attachment") -> str:
    """`attachment; filename="v_deo.csv"; filename*=UTF-8''vid%C3%A9o.csv` (RFC 6266 section 4.3)."""
    return f"{kind}; filename=\"{ascii_fallback(filename)}\"; filename*=UTF-8''{quote(filename, safe='')}"
