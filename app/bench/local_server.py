"""The panotrack app under uvicorn on 127.0.0.1 in a thread, for a harness (and the tests) that
drive it with a browser in the same process."""
from __future__ import annotations

import contextlib
import threading
import time


@contextlib.contextmanager
def serve_in_thread(app):
    """uvicorn on 127.0.0.1 (any free port) in a thread: yields the base URL; stops and joins it."""
    import uvicorn

    srv = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning", lifespan="on"))
    th = threading.Thread(target=srv.run, daemon=True)
    th.start()
    deadline = time.time() + 20
    while not srv.started and time.time() < deadline and th.is_alive():
        time.sleep(0.05)
    if not srv.started:
        raise RuntimeError("uvicorn did not start")
    port = srv.servers[0].sockets[0].getsockname()[1]
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        srv.should_exit = True
        th.join(10)
        if th.is_alive():
            raise RuntimeError("uvicorn did not stop")
