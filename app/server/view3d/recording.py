"""Demo exports of a session: `.viser` recording, standalone HTML player, tracks JSONL.

The standalone HTML is viser's own single-file client (viser_adapter.py) with the recording
inlined (base64) and a small shim in front: the client fetches `?playbackPath=<name>`, and the
shim answers that fetch from the inlined bytes, so the file plays from disk with no server.
"""
from __future__ import annotations

import base64
from pathlib import Path

from panotrack.pipeline.io.atomic import atomic_write_bytes, atomic_write_text
from panotrack.pipeline.io.tracks_jsonl import tracks_text

from panotrack.app.server.view3d.scene_view import export_recording
from panotrack.app.server.view3d.viser_adapter import client_html
from panotrack.app.server.sessions.manager import Session

EMBED_NAME = "panotrack-embedded.viser"


def session_recording(session: Session, trail_length: int = 30) -> bytes:
    results = session.results()
    fps = getattr(getattr(session, "frames", None), "fps", None) or max(session.stats.fps, 1.0)
    return export_recording(results, getattr(session, "annotations", None), fps, trail_length=trail_length)


def standalone_html(recording: bytes, title: str = "panotrack recording") -> str:
    b64 = base64.b64encode(recording).decode("ascii")
    shim = f"""<script>
(function () {{
  var NAME = "{EMBED_NAME}";
  var raw = atob("{b64}");
  var bytes = new Uint8Array(raw.length);
  for (var i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
  var realFetch = window.fetch.bind(window);
  window.fetch = function (input, init) {{
    var url = typeof input === "string" ? input : (input && input.url) || String(input);
    if (url.indexOf(NAME) !== -1) {{
      return Promise.resolve(new Response(bytes.slice(0), {{status: 200, headers: {{
        "Content-Type": "application/octet-stream", "Content-Length": String(bytes.length)}}}}));
    }}
    return realFetch(input, init);
  }};
  var q = new URLSearchParams(window.location.search);
  if (!q.get("playbackPath")) {{
    q.set("playbackPath", NAME);
    try {{ history.replaceState(null, "", window.location.pathname + "?" + q.toString()); }} catch (e) {{}}
  }}
}})();
</script>"""
    page = client_html(title)
    head = page.find("<head>")
    if head < 0:
        return shim + page
    return page[: head + 6] + "\n" + shim + page[head + 6 :]


def write_exports(session: Session, out_dir: Path, trail_length: int = 30) -> dict[str, Path]:
    """Write <stem>.viser, <stem>.html and <stem>.tracks.jsonl into out_dir (atomic)."""
    out_dir = Path(out_dir)
    stem = Path(session.source).stem if session.kind == "recorded" else "live"
    data = session_recording(session, trail_length)
    return {
        "viser": atomic_write_bytes(out_dir / f"{stem}.viser", data),
        "html": atomic_write_text(out_dir / f"{stem}.html", standalone_html(data, f"panotrack: {session.label}")),
        "tracks": atomic_write_text(out_dir / f"{stem}.tracks.jsonl", tracks_text(session.results())),
    }
