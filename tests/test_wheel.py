"""The built wheel is the whole product (issue 26): built from the repository's own build inputs,
installed in a fresh virtual environment, it puts one top-level package, `panotrack`, into
site-packages (no `app`, no `pipeline`), its front door's names resolve, and `panotrack serve` from
that environment serves the viewer and the panel with every module and style sheet they load.

The fresh environment takes the dependencies from this one's site-packages (a .pth line added after
the wheel is installed, so pip never sees this checkout's editable install); a .pth line adds a
folder to sys.path without running the .pth files in it, so the editable finder stays out and the
`panotrack` imported there is the wheel's. It runs from a folder outside the checkout with no
PYTHONPATH, so nothing of the checkout is reachable.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import urllib.request
import zipfile
from pathlib import Path
from urllib.parse import urljoin

import pytest

from panel_fixtures import make_video
from server_support import start_serve, stop_serve

ROOT = Path(__file__).resolve().parents[1]
# what the build reads (pyproject.toml, setup.py's package mapping, the readme and licence)
BUILD_INPUTS = ("pyproject.toml", "setup.py", "README.md", "LICENSE", "panotrack", "app", "pipeline", "web_static")
MODULE_IMPORT = re.compile(r"""\bfrom\s+"(\.{1,2}/[^"]+)\"""")
PAGE_REF = re.compile(r"""\b(?:src|href)="([^"#:]+)\"""")


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory) -> dict:
    """{"wheel", "python", "bin", "site"} of a fresh venv with the built wheel installed."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    for name in BUILD_INPUTS:
        item = ROOT / name
        if item.is_dir():
            shutil.copytree(item, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"))
        else:
            src.mkdir(exist_ok=True)
            shutil.copy2(item, src / name)
    dist = tmp / "dist"
    # this environment's setuptools (the `test` extra): no download, no build isolation
    run([sys.executable, "-m", "pip", "wheel", "--quiet", "--disable-pip-version-check", "--no-deps",
         "--no-build-isolation", "--wheel-dir", str(dist), str(src)])
    (wheel,) = dist.glob("panotrack-*.whl")
    venv = tmp / "venv"
    run([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    python = venv / "bin" / "python"
    run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--disable-pip-version-check",
         "--no-deps", "--no-index", str(wheel)])
    site = Path(run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).strip())
    deps = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    (site / "_panotrack_test_dependencies.pth").write_text("".join(f"{d}\n" for d in sorted(deps)))
    return {"wheel": wheel, "python": python, "bin": venv / "bin", "site": site, "cwd": tmp}


def run(cmd: list[str], cwd: Path | None = None) -> str:
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=clean_env(), timeout=300)
    assert res.returncode == 0, f"{cmd}: {res.stderr[-2000:]}"
    return res.stdout


def clean_env() -> dict:
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}


def test_the_wheel_holds_one_package_with_its_pages(wheel_env):
    names = zipfile.ZipFile(wheel_env["wheel"]).namelist()
    top = {n.split("/", 1)[0] for n in names if not n.split("/", 1)[0].endswith(".dist-info")}
    assert top == {"panotrack"}
    for page in ("index.html", "annotate.html", "viewer.css", "annotate.css", "js/viewer/main.js", "js/annotate/main.js"):
        assert f"panotrack/web_static/{page}" in names, page
    shipped = {n.removeprefix("panotrack/web_static/") for n in names if n.startswith("panotrack/web_static/")}
    in_checkout = {p.relative_to(ROOT / "web_static").as_posix() for p in (ROOT / "web_static").rglob("*")
                   if p.is_file() and "__pycache__" not in p.parts}
    assert in_checkout <= shipped, in_checkout - shipped
    # every module of the checkout, under its installed name (a folder without __init__.py is left out)
    mapped = {"panotrack": "panotrack", "app": "panotrack/app", "pipeline": "panotrack/pipeline"}
    modules = {f"{mapped[folder]}/{p.relative_to(ROOT / folder).as_posix()}" for folder in mapped
               for p in (ROOT / folder).rglob("*.py") if "__pycache__" not in p.parts}
    assert modules <= set(names), sorted(modules - set(names))[:10]


def test_the_fresh_venv_has_no_top_level_app_or_pipeline_and_a_working_front_door(wheel_env):
    site = wheel_env["site"]
    assert not (site / "app").exists() and not (site / "pipeline").exists()
    code = """
import importlib.util, json, sys
import panotrack
out = {"file": panotrack.__file__, "top": {m: importlib.util.find_spec(m) is not None for m in ("app", "pipeline")},
       "names": {}}
import panotrack.app.server.main as main
out["app"] = main.__file__
out["pages"] = str(main.WEB_STATIC)
for name in panotrack.__all__:
    value = getattr(panotrack, name)
    out["names"][name] = sys.modules[value.__module__].__file__
print(json.dumps(out))
"""
    got = json.loads(run([str(wheel_env["python"]), "-c", code], cwd=wheel_env["cwd"]))
    assert got["top"] == {"app": False, "pipeline": False}
    for path in (got["file"], got["app"], got["pages"], *got["names"].values()):
        assert Path(path).is_relative_to(site), path  # the wheel's, never the checkout's
    assert set(got["names"]) >= {"TrackingPipeline", "open_source", "FrameResult", "PanotrackConfig"}


@pytest.mark.model
def test_serve_from_the_wheel_serves_the_viewer_and_the_panel(wheel_env, tmp_path):
    video = make_video(tmp_path / "data" / "walk.mp4")
    proc, started = start_serve([str(video), "--data-dir", str(video.parent), "--annotations", str(tmp_path / "ann")],
                                cwd=tmp_path, command=[str(wheel_env["bin"] / "panotrack")], env=clean_env())
    try:
        base = started["url"]
        for page in ("", "annotate.html"):
            loaded = crawl(urljoin(base, page))
            kinds = {url.rsplit(".", 1)[-1] for url in loaded}
            assert {"html", "css", "js"} <= kinds, (page, sorted(loaded))
            assert sum(u.endswith(".js") for u in loaded) >= 5, (page, sorted(loaded))
        with urllib.request.urlopen(base + "api/info", timeout=30) as r:
            assert json.loads(r.read())["viser"] is True  # the 3D view too, from the installed server
        with urllib.request.urlopen(base + "viser/", timeout=30) as r:
            assert r.headers["content-type"].startswith("text/html")
    finally:
        code, err = stop_serve(proc)
    assert code == 0 and "Traceback" not in err, err


def crawl(page_url: str) -> set[str]:
    """Every same-origin file a page loads (its style sheets and module scripts, and every module
    those import), each fetched with a 200 of its type; -> their URLs."""
    seen: set[str] = set()
    todo = [page_url]
    while todo:
        url = todo.pop()
        if url in seen:
            continue
        with urllib.request.urlopen(url, timeout=30) as r:
            assert r.status == 200, url
            ctype, text = r.headers["content-type"], r.read().decode("utf-8")
        seen.add(url if not url.endswith("/") else url + "index.html")
        if ctype.startswith("text/html"):
            refs = [ref for ref in PAGE_REF.findall(text) if ref.endswith((".js", ".css"))]
        elif "javascript" in ctype:
            refs = MODULE_IMPORT.findall(text)
        else:
            assert ctype.startswith("text/css"), (url, ctype)
            refs = []
        todo += [urljoin(url, ref) for ref in refs]
    return seen
