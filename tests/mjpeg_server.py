"""A tiny MJPEG-over-HTTP server on 127.0.0.1 for live-source tests (multipart/x-mixed-replace).

`stall_after` frames into each connection it stops sending for `stall_s` seconds and then drops
the connection; while `down` is set it refuses to serve (HTTP 503), so a client must reconnect.
"""
from __future__ import annotations

import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2
import numpy as np

BOUNDARY = "panotrackframe"


class MjpegServer:
    def __init__(self, size=(256, 128), fps: float = 20.0, stall_after: int | None = None, stall_s: float = 3.0):
        self.size, self.fps = size, fps
        self.stall_after, self.stall_s = stall_after, stall_s
        self.sent = 0
        self.connections = 0
        self.down = threading.Event()
        self._stop = threading.Event()
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *a):
                pass

            def do_GET(self):
                if outer.down.is_set():
                    self.send_error(503)
                    return
                outer.connections += 1
                self.send_response(200)
                self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
                self.end_headers()
                n = 0
                try:
                    while not outer._stop.is_set():
                        if outer.stall_after is not None and n >= outer.stall_after:
                            outer._stop.wait(outer.stall_s)  # the stall: connection open, nothing sent
                            return
                        w, h = outer.size
                        img = np.full((h, w, 3), 30, np.uint8)
                        img[:, (outer.sent * 7) % w] = 255
                        jpg = cv2.imencode(".jpg", img)[1].tobytes()
                        self.wfile.write(f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpg)}\r\n\r\n".encode())
                        self.wfile.write(jpg + b"\r\n")
                        self.wfile.flush()
                        outer.sent += 1
                        n += 1
                        time.sleep(1.0 / outer.fps)
                except (BrokenPipeError, ConnectionResetError):
                    return

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/stream.mjpg"
        self._thread = threading.Thread(target=self.httpd.serve_forever, name="mjpeg-test-server", daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self.httpd.shutdown()
        self.httpd.server_close()
        self._thread.join(5)
