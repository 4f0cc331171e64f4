"""`panotrack serve [SOURCE]`: one FastAPI app under uvicorn, the tracker on a source, a 3D view.

Binds 127.0.0.1 unless told otherwise (then a token is required) and prints the one URL to
open. Everything a user can get wrong (a missing SOURCE, a taken port, a missing model, a
non-loopback host without a token) is checked before the server starts and reported as one line.
"""
from __future__ import annotations

import logging
import socket
import sys
import threading
import time

from panotrack.pipeline.config import STRATEGY_NAMES
from panotrack.pipeline.errors import InputError

from ..robot_io import add_bag_input_flags, add_robot_output_flags
from ._common import add_backend_flags, add_json_flag, add_model_flag, backend_config, print_json


def register(sub) -> None:
    p = sub.add_parser("serve", help="run the tracker on a video, folder, camera or stream and serve the live 3D view")
    p.add_argument("source", nargs="?", default=None, metavar="SOURCE",
                   help="video file, folder of frames, ROS bag, camera (/dev/videoN or an index) or RTSP/HTTP URL "
                        "(default: the built-in demo scene)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1; anything else needs --token)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000; 0 = any free port)")
    p.add_argument("--token", default=None, help="access token required on every request (default: $PANOTRACK_TOKEN)")
    p.add_argument("--data-dir", action="append", default=None, metavar="DIR",
                   help="folder whose files the API may open (repeatable; default: the current folder)")
    p.add_argument("--annotations", default="annotations", metavar="DIR", help="ground-truth folder (default ./annotations)")
    p.add_argument("--tracks-dir", action="append", default=None, metavar="DIR",
                   help="a `panotrack batch --out` folder: the panel's Prefill reads each video's <stem>.tracks.jsonl "
                        "from it (repeatable)")
    p.add_argument("--strategy", default="tiles", choices=STRATEGY_NAMES,
                   help="detection strategy (default: tiles, which shows everyone around the robot at full resolution, "
                        "for watching; `track` defaults to roi, the best at keeping the target and the fastest; "
                        "switch at run time in the page)")
    p.add_argument("--play", action="store_true",
                   help="play a recorded SOURCE at once (default: wait on its first frame until the page, or a "
                        "client's play request, starts it)")
    p.add_argument("--viser-port", type=int, default=0, help="internal port of the 3D view on 127.0.0.1 (default: any free)")
    p.add_argument("--allowed-host", action="append", default=None, metavar="NAME",
                   help="also answer requests for this Host name (repeatable; e.g. the robot's DNS name behind a "
                        "proxy). Others get 400: a page elsewhere cannot reach this server by re-pointing its DNS")
    p.add_argument("--allow-sources", action="store_true",
                   help="let API clients open cameras and network streams (rtsp, http, udp, /dev/video*); "
                        "default: only files under --data-dir (SOURCE on this command line is always allowed)")
    p.add_argument("--log-level", default="warning", choices=("debug", "info", "warning", "error"))
    p.add_argument("--foxglove-port", type=int, default=None, metavar="PORT",
                   help="also run a Foxglove WebSocket server on PORT (loopback only: it cannot check a token) "
                        "with the shown session's scene, transforms, panorama and 2D overlays")
    add_bag_input_flags(p)
    add_robot_output_flags(p, bag=False)
    add_model_flag(p)
    add_backend_flags(p)
    add_json_flag(p)
    p.set_defaults(func=_serve)


def bind_socket(host: str, port: int) -> socket.socket:
    """Bind now (so the printed URL has the real port and a taken port is a clear error)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        if exc.errno in (98, 48):  # EADDRINUSE (Linux, macOS)
            raise InputError(f"--port {port}: already in use on {host}; choose another (or --port 0)") from None
        raise InputError(f"--host {host} --port {port}: cannot bind ({exc.strerror})") from None
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def _check_first_frame(opened) -> None:
    """A recorded SOURCE whose first frame cannot be tracked (1x1 px, not a panorama) is refused
    now, in one line, not after the page has opened."""
    from panotrack.pipeline.camera import check_frame_size

    first = opened.frames.read_next()
    if first is None:
        raise InputError(f"SOURCE {opened.label}: no readable frame")
    h, w = first[2].shape[:2]
    try:
        check_frame_size(w, h)
    except InputError as exc:
        raise InputError(f"SOURCE {opened.label}: {exc}") from None


def _threads_left(grace_s: float) -> list[str]:
    """Threads other than main still alive after a grace period (idle pool workers wind down)."""
    deadline = time.monotonic() + grace_s
    while True:
        left = [t for t in threading.enumerate() if t is not threading.main_thread() and t.is_alive()]
        if not left or time.monotonic() > deadline:
            return [t.name for t in left]
        left[0].join(max(0.0, min(0.2, deadline - time.monotonic())))


def _serve(args) -> int:
    import uvicorn

    from panotrack.app.server.main import create_app, uvicorn_config
    from panotrack.app.server.settings import Settings, is_loopback
    from panotrack.app.server.sessions.source_open import open_source_spec
    from panotrack.pipeline.detection import model_store

    settings = Settings.from_env(
        host=args.host, port=args.port, token=args.token,
        data_dirs=tuple(args.data_dir) if args.data_dir else None,
        annotations_dir=args.annotations, model_path=args.model, default_strategy=args.strategy,
        tracks_dirs=tuple(args.tracks_dir) if args.tracks_dir else None, source=args.source, viser_port=args.viser_port, autoplay=args.play,
        image_topic=args.image_topic, odom_topic=args.odom_topic, odom_frame=args.odom_frame, base_frame=args.base_frame,
        foxglove_port=args.foxglove_port, rosbridge=args.rosbridge,
        allowed_hosts=tuple(args.allowed_host or ()), allow_sources=args.allow_sources or None,
        backend=args.backend, precision=args.precision,
    )
    say = (lambda s: None) if args.json else (lambda s: print(s, flush=True))
    # cheap checks first, each a one-line error: the robot outputs, the SOURCE, the port, the model; then the scene
    if settings.foxglove_port is not None:
        from panotrack.app.server.robot.robot_outputs import foxglove_host

        try:  # free now, or a one-line error before anything starts
            bind_socket(foxglove_host(settings), settings.foxglove_port).close()
        except InputError as exc:
            raise InputError(f"--foxglove-port {settings.foxglove_port}: {str(exc).split(': ', 1)[-1]}") from None
    if settings.rosbridge and not settings.rosbridge.startswith(("ws://", "wss://")):
        raise InputError(f"--rosbridge {settings.rosbridge!r} must be a WebSocket URL such as ws://robot:9090")
    opened = open_source_spec(args.source, settings, trusted=True) if args.source is not None else None
    if opened is not None and opened.frames is not None:
        try:
            _check_first_frame(opened)
        finally:
            opened.frames.close()
    sock = bind_socket(settings.host, settings.port)
    try:
        model_store.check_model(settings.model_path)
        # `auto` measured now (first run on this machine) rather than under a session's first frame
        backend_config(args)
        if opened is None:
            say("panotrack: preparing the default scene (rendered once, then cached)...")
            opened = open_source_spec(None, settings, trusted=True)
            opened.frames.close()
    except BaseException:
        sock.close()
        raise
    port = sock.getsockname()[1]
    shown_host = settings.host if ":" not in settings.host else f"[{settings.host}]"
    url = f"http://{shown_host}:{port}/" + (f"?token={settings.token}" if settings.token else "")
    logging.basicConfig(level=args.log_level.upper(), format="panotrack: %(message)s")
    app = create_app(settings)
    server = uvicorn.Server(uvicorn_config(app, args.log_level))
    if args.json:
        print_json({"url": url, "host": settings.host, "port": port, "source": opened.label})
        sys.stdout.flush()
    else:
        where = "" if is_loopback(settings.host) else "  (reachable from the network: keep the token secret)"
        say(f"panotrack: serving {opened.label}")
        say(f"panotrack: open {url}{where}")
        if settings.foxglove_port:
            say(f"panotrack: Foxglove: open ws://{settings.host}:{settings.foxglove_port} "
                "(layout: docs/foxglove/panotrack_layout.json, or write it with "
                "`python -m panotrack.pipeline.io.foxglove_layout > panotrack_layout.json`)")
    try:
        server.run(sockets=[sock])
    except KeyboardInterrupt:
        pass  # uvicorn re-raises Ctrl+C after its graceful shutdown: for `serve` that is the normal stop
    finally:
        sock.close()
    say("panotrack: server stopped")
    left = _threads_left(grace_s=3.0)
    if left:
        print(f"panotrack: warning: threads still running at exit: {', '.join(left)}", file=sys.stderr)
    return 0
