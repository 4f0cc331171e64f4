"""Server settings in one place (FastAPI "bigger applications": one Settings, one dependency).

`Settings` is a frozen dataclass built once by `panotrack serve` (or a test) and handed to
`create_app`; routes read it through the `get_settings` dependency, never from a global.
"""
from __future__ import annotations

import ipaddress
import os
from dataclasses import dataclass, field
from pathlib import Path

from panotrack.pipeline.config import STRATEGY_NAMES
from panotrack.pipeline.errors import InputError

LOOPBACK_NAMES = ("localhost",)


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and "localhost": only then may the server run without a token."""
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class Settings:
    host: str = "127.0.0.1"
    port: int = 8000
    token: str | None = None  # required (query ?token= or header X-Panotrack-Token) when not loopback
    data_dirs: tuple[Path, ...] = field(default_factory=lambda: (Path.cwd(),))
    annotations_dir: Path = field(default_factory=lambda: Path("annotations"))
    # `panotrack batch --out` folders: the panel's Prefill reads <stem>.tracks.jsonl from them too
    tracks_dirs: tuple[Path, ...] = ()
    cache_dir: Path | None = None  # rendered default scene; None = pipeline.detection.model_store's default (~/.cache/panotrack)
    model_path: str | None = None  # None = $PANOTRACK_MODEL, else the cache
    # inference runtime and precision of every session (a session's params `detector.backend` /
    # `precision` override them); "auto" = $PANOTRACK_BACKEND, else the measured choice (README, Speed)
    backend: str = "auto"
    precision: str = "auto"
    default_strategy: str = "tiles"
    source: str | None = None  # the session opened at start-up (None = the default scene)
    open_default_session: bool = True  # False in API tests that make their own sessions
    # the start-up session (a recorded one) waits on its first frame until a page or a client
    # asks it to play (`serve --play`: at once), so nobody arrives in the middle of the video
    autoplay: bool = False
    viser_port: int = 0  # internal viser port on 127.0.0.1 (0 = pick a free one)
    enable_viser: bool = True
    trail_length: int = 30  # frames of trail per track in the 3D view
    max_sessions: int = 8  # each session holds its own model session and result cache
    live_stall_s: float = 5.0  # a live stream silent this long is closed and reopened (with backoff)
    live_backoff_s: float = 0.5  # first reconnect delay; doubles up to 8 s
    max_annotation_bytes: int = 16 * 1024 * 1024  # annotation panel: PUT bodies above this get 413
    # permessage-deflate on the WebSockets (3D relay, /ws/tracks): off, because zlib on every
    # frame's messages costs the robot's CPU and a LAN has the bandwidth (on for slow links)
    ws_compression: bool = False
    # a ROS bag as SOURCE (docs/robot.md): its image topic and odometry (None: chosen from the bag)
    image_topic: str | None = None
    odom_topic: str | None = None
    odom_frame: str = "odom"
    base_frame: str = "base_link"
    # live robot outputs of the shown session: a Foxglove WebSocket server, a rosbridge client
    foxglove_port: int | None = None
    rosbridge: str | None = None
    # -- hardening (guard.py) --
    allowed_hosts: tuple[str, ...] = ()  # Host names accepted besides the ones bound (`--allowed-host`)
    # cameras and network streams (rtsp, http, udp, /dev/video*) through the API: only when asked
    # for (`--allow-sources`); the command line's SOURCE is always allowed
    allow_sources: bool = False
    max_body_bytes: int = 1024 * 1024  # any other request body above this gets 413

    def __post_init__(self) -> None:
        if self.default_strategy not in STRATEGY_NAMES:
            raise InputError(f"--strategy must be one of {', '.join(STRATEGY_NAMES)}, not {self.default_strategy!r}")
        if not (0 <= int(self.port) <= 65535):
            raise InputError(f"--port must be 0..65535, not {self.port}")
        if not is_loopback(self.host) and not self.token:
            raise InputError(
                f"--host {self.host} is not loopback: a --token is required (or set PANOTRACK_TOKEN)"
            )
        from panotrack.pipeline.detection.backends import BACKEND_NAMES, PRECISION_NAMES

        if self.backend not in BACKEND_NAMES:
            raise InputError(f"--backend must be one of {', '.join(BACKEND_NAMES)}, not {self.backend!r}")
        if self.precision not in PRECISION_NAMES:
            raise InputError(f"--precision must be one of {', '.join(PRECISION_NAMES)}, not {self.precision!r}")
        if self.foxglove_port is not None and not (0 <= int(self.foxglove_port) <= 65535):
            raise InputError(f"--foxglove-port must be 0..65535, not {self.foxglove_port}")
        _check_ranges(self)
        object.__setattr__(self, "data_dirs", tuple(Path(d).resolve() for d in self.data_dirs))
        object.__setattr__(self, "annotations_dir", Path(self.annotations_dir).resolve())
        for d in self.data_dirs:
            if not d.is_dir():
                raise InputError(f"--data-dir {d} is not a folder")
        if self.annotations_dir.exists() and not self.annotations_dir.is_dir():
            raise InputError(f"--annotations {self.annotations_dir} is a file, not a folder")
        object.__setattr__(self, "allowed_hosts", tuple(_host_names(self.allowed_hosts)))
        object.__setattr__(self, "tracks_dirs", tuple(Path(d).resolve() for d in self.tracks_dirs))
        for d in self.tracks_dirs:
            if not d.is_dir():
                raise InputError(f"--tracks-dir {d} is not a folder")

    def allowed_host_names(self) -> "HostNames":
        """The Host header names this server answers to (guard.py): the bound address; on loopback
        also localhost, 127.0.0.1 and ::1; on a wildcard address (0.0.0.0, ::) any IP address and
        this machine's names (hostname, hostname.local, FQDN); plus `allowed_hosts`."""
        names = {self.host.lower(), *self.allowed_hosts}
        wildcard = self.host in ("0.0.0.0", "::", "")
        if is_loopback(self.host):
            names |= {"localhost", "127.0.0.1", "::1"}
        if wildcard:
            import socket

            host = socket.gethostname().lower()
            names |= {host, f"{host}.local", socket.getfqdn().lower(), "localhost"}  # .local: mDNS (avahi)
        return HostNames(frozenset(names), any_ip=wildcard)

    @property
    def token_required(self) -> bool:
        return bool(self.token)

    @classmethod
    def from_env(cls, **overrides) -> "Settings":
        """Settings with PANOTRACK_TOKEN / PANOTRACK_MODEL as fallbacks for unset values."""
        if overrides.get("token") is None and os.environ.get("PANOTRACK_TOKEN"):
            overrides["token"] = os.environ["PANOTRACK_TOKEN"]
        if overrides.get("model_path") is None and os.environ.get("PANOTRACK_MODEL"):
            overrides["model_path"] = os.environ["PANOTRACK_MODEL"]
        return cls(**{k: v for k, v in overrides.items() if v is not None})


@dataclass(frozen=True)
class HostNames:
    """A set of host names; with any_ip, every IP literal too (an address cannot be re-pointed
    by DNS, so it is no rebinding risk)."""

    names: frozenset
    any_ip: bool = False

    def __contains__(self, name: str) -> bool:
        if name in self.names:
            return True
        if self.any_ip:
            try:
                ipaddress.ip_address(name)
                return True
            except ValueError:
                return False
        return False


def _host_names(hosts) -> list[str]:
    out = []
    for h in hosts or ():
        h = str(h).strip().lower()
        if not h or any(c in h for c in "/ @?#") or len(h) > 253:
            raise InputError(f"--allowed-host {h!r} must be a host name or address (no scheme, port or path)")
        out.append(h.strip("[]"))
    return out


def _port(name: str, value, allow_none: bool = False) -> None:
    if value is None and allow_none:
        return
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 65535:
        raise InputError(f"{name} must be a port number 0..65535, not {value!r}")


def _check_ranges(s: "Settings") -> None:
    """Every number of the settings in its range: one line at start-up, never a hang later."""
    from panotrack.pipeline.param_ranges import Range

    _port("--port", s.port)
    _port("--viser-port", s.viser_port)
    _port("--foxglove-port", s.foxglove_port, allow_none=True)
    for name, rng in (("trail_length", Range(0, 10000, integer=True)), ("max_sessions", Range(1, 64, integer=True)),
                      ("live_stall_s", Range(0.1, 3600.0)), ("live_backoff_s", Range(0.01, 60.0)),
                      ("max_annotation_bytes", Range(1024, 1 << 30, integer=True)),
                      ("max_body_bytes", Range(1024, 1 << 30, integer=True))):
        rng.check(name, getattr(s, name))
