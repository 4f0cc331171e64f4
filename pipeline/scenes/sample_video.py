"""OpenCV's sample video vtest.avi in the cache: the source of the side- and back-view scene people.

vtest.avi (OpenCV's sample data, Apache-2.0 AND BSD-3-Clause; Debian ships it in the package
`opencv-doc`) is 795 frames of 768x576 at 10 fps from a static, elevated camera over a campus
square where about ten people walk in all directions, 60-130 px tall, seen from the front, the
side and from behind. `provision()` runs at `panotrack model fetch` time only, never at run time:

    1. an explicit copy (`model fetch --vtest PATH`, or $PANOTRACK_VTEST), else
    2. the cached copy <cache>/assets/vtest.avi if its sha256 matches, else
    3. Debian's installed copy (/usr/share/doc/opencv-doc/examples/data/vtest.avi), else
    4. `apt-get download opencv-doc` (no root needed) into a temporary folder and the one file
       taken out of the .deb with `dpkg-deb --fsys-tarfile | tar -xO`.

Every source is checked against VIDEO_SHA256 and stored atomically (temp file + os.replace). If
none works, one PanotrackError line says how to fix it.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Callable

from ..detection import model_store
from ..errors import PanotrackError, first_line

VIDEO = "vtest.avi"
VIDEO_SHA256 = "45cddc9490be69345cbdab64ca583be65987e864ca408038e648db99e10516cf"
VIDEO_ENV = "PANOTRACK_VTEST"
DEBIAN_PACKAGE = "opencv-doc"
DEBIAN_PATH = Path("/usr/share/doc/opencv-doc/examples/data/vtest.avi")
LICENSE = "Apache-2.0 AND BSD-3-Clause (OpenCV sample data, via Debian opencv-doc)"
FIX_HINT = (f"install it with `apt-get install {DEBIAN_PACKAGE}`, or point `panotrack model fetch --vtest PATH` "
            f"(or ${VIDEO_ENV}) at a copy of OpenCV's samples/data/{VIDEO}")
APT_TIMEOUT_S = 900


def video_path(cache: Path | None = None) -> Path:
    """The cached vtest.avi; PanotrackError naming the fix when it was never provisioned."""
    path = model_store.assets_dir(cache) / VIDEO
    if not path.is_file():
        raise PanotrackError(f"the side- and back-view scene people come from {path}, which is missing; "
                             "run `panotrack model fetch` to provision it")
    return path


def _matches(path: Path) -> bool:
    try:
        return path.is_file() and model_store.sha256_file(path) == VIDEO_SHA256
    except OSError:
        return False


def _store(src: Path, dest: Path) -> None:
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(f".{dest.name}.{os.getpid()}.tmp")
    try:
        shutil.copyfile(src, tmp)
        if not _matches(tmp):
            raise PanotrackError(f"copying {src} to {dest} gave a file with the wrong sha256; disk full?")
        os.replace(tmp, dest)
    finally:
        tmp.unlink(missing_ok=True)


def check_explicit(source: str | os.PathLike) -> Path:
    """A user's copy of vtest.avi -> its path; PanotrackError (one line) if missing or not the file."""
    path = Path(source).expanduser()
    if not path.is_file():
        raise PanotrackError(f"{path}: {VIDEO} not found (from --vtest or ${VIDEO_ENV}); {FIX_HINT}")
    if not _matches(path):
        raise PanotrackError(f"{path}: not OpenCV's {VIDEO} (sha256 differs from {VIDEO_SHA256[:12]}...); {FIX_HINT}")
    return path


def download_from_debian(work: Path, run=subprocess.run) -> Path:
    """`apt-get download opencv-doc` into `work`, then the video out of the .deb -> its path there."""
    for tool in ("apt-get", "dpkg-deb", "tar"):
        if shutil.which(tool) is None:
            raise PanotrackError(f"cannot download {DEBIAN_PACKAGE}: `{tool}` is not installed (not Debian?); {FIX_HINT}")
    try:
        proc = run(["apt-get", "download", DEBIAN_PACKAGE], cwd=work, capture_output=True, text=True, timeout=APT_TIMEOUT_S)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise PanotrackError(f"`apt-get download {DEBIAN_PACKAGE}` failed ({first_line(exc)}); {FIX_HINT}") from None
    debs = sorted(work.glob(f"{DEBIAN_PACKAGE}_*.deb"))
    if proc.returncode != 0 or not debs:
        tail = " | ".join((proc.stderr or proc.stdout or "no output").strip().splitlines()[-2:])
        raise PanotrackError(f"`apt-get download {DEBIAN_PACKAGE}` failed ({tail}); {FIX_HINT}")
    out = work / VIDEO
    member = "." + str(DEBIAN_PATH)
    with open(out, "wb") as fh:
        tar = subprocess.Popen(["dpkg-deb", "--fsys-tarfile", str(debs[0])], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        ext = subprocess.run(["tar", "-xO", member], stdin=tar.stdout, stdout=fh, stderr=subprocess.PIPE)
        tar.stdout.close()
        tar.wait()
    if ext.returncode != 0 or tar.returncode != 0 or out.stat().st_size == 0:
        raise PanotrackError(f"{debs[0].name} has no {member}; {FIX_HINT}")
    return out


def provision(
    cache: Path | None = None,
    source: str | os.PathLike | None = None,
    log: Callable[[str], None] = print,
    debian_path: Path = DEBIAN_PATH,
    download: Callable[[Path], Path] | None = download_from_debian,
) -> Path:
    """Make <cache>/assets/vtest.avi present and verified (see the module docstring) -> its path.

    `debian_path` and `download` are the installed copy and the downloader (tests replace them).
    """
    dest = model_store.assets_dir(cache) / VIDEO
    source = source if source is not None else os.environ.get(VIDEO_ENV) or None
    if source is not None:
        src = check_explicit(source)
        if not _matches(dest):
            _store(src, dest)
        log(f"{VIDEO} provisioned from {src}: {dest}")
        return dest
    if _matches(dest):
        log(f"{VIDEO} already provisioned: {dest}")
        return dest
    if _matches(debian_path):
        _store(debian_path, dest)
        log(f"{VIDEO} provisioned from the installed {DEBIAN_PACKAGE}: {dest}")
        return dest
    if download is None:
        raise PanotrackError(f"{VIDEO} is not provisioned and {debian_path} is missing; {FIX_HINT}")
    work = Path(tempfile.mkdtemp(prefix="panotrack-vtest-"))
    try:
        log(f"downloading Debian's {DEBIAN_PACKAGE} (~95 MB) for OpenCV's {VIDEO} (the side/back-view scene people)")
        got = download(work)
        if not _matches(got):
            raise PanotrackError(f"the {VIDEO} in Debian's {DEBIAN_PACKAGE} has an unexpected sha256; {FIX_HINT}")
        _store(got, dest)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    log(f"{VIDEO} provisioned from Debian's {DEBIAN_PACKAGE}: {dest}")
    return dest
