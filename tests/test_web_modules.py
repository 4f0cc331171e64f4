"""The browser code's pure modules (web_static/js), run in Node with its own test runner.

The panel's document operations, undo/redo, the save queue with its 409 replay, the cylinder
view transform and the key map, and the live view's pacing and API client, are ES modules with
no DOM access, so Node runs them as they are served (no build step). tests/js/*.test.mjs hold
the cases; this file runs each with `node --test` and checks that the pure modules stay pure.
The pages themselves are tested in Chromium (test_panel_browser.py, test_server_browser.py).
"""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
JS = ROOT / "web_static" / "js"
NODE_TESTS = sorted((ROOT / "tests" / "js").glob("*.test.mjs"))

# modules that must run without a page: Node tests import them, and nothing they import may
# need a DOM either
PURE = [
    "annotate/api.js", "annotate/cylinder.js", "annotate/document.js", "annotate/edits.js",
    "annotate/history.js", "annotate/interp.js", "annotate/keymap.js", "annotate/labels.js", "annotate/palette.js",
    "annotate/save-queue.js", "annotate/state.js", "viewer/api.js", "viewer/keys.js", "viewer/pacing.js",
    "viewer/timeline.js", "viewer/tracks.js", "viewer/words.js",
]
# a browser global used as such: not a property (`body.document`) and not inside a string
BROWSER_GLOBALS = re.compile(r"(?<![.\w$])(document|window|location|localStorage|history|requestAnimationFrame|Image|WebSocket)\b")
IMPORT = re.compile(r"""^import\s[^;]*?from\s+"([^"]+)";""", re.M | re.S)


def _code(path: Path) -> str:
    """The module without comments and string literals, which may name the DOM."""
    text = re.sub(r"/\*.*?\*/", "", path.read_text(), flags=re.S)
    text = re.sub(r"(^|\s)//.*$", "", text, flags=re.M)
    return re.sub(r'"(?:[^"\\\n]|\\.)*"', '""', text)


def test_every_module_imports_existing_files_by_relative_path():
    modules = sorted(JS.rglob("*.js"))
    assert len(modules) >= 20
    for m in modules:
        for spec in IMPORT.findall(m.read_text()):
            assert spec.startswith("./"), f"{m.relative_to(ROOT)} imports {spec!r}: only sibling modules, no build step"
            assert (m.parent / spec).is_file(), f"{m.relative_to(ROOT)} imports a missing {spec}"


def test_the_modules_import_each_other_without_cycles():
    graph = {m: [(m.parent / spec).resolve() for spec in IMPORT.findall(m.read_text())] for m in JS.rglob("*.js")}
    done: set[Path] = set()

    def visit(m: Path, path: tuple[Path, ...]) -> None:
        assert m not in path, "import cycle: " + " -> ".join(p.relative_to(JS).as_posix() for p in (*path, m))
        if m in done:
            return
        for dep in graph[m]:
            visit(dep, (*path, m))
        done.add(m)

    for m in graph:
        visit(m, ())


@pytest.mark.parametrize("name", PURE)
def test_pure_modules_use_no_browser_globals_and_import_only_pure_modules(name):
    path = JS / name
    code = _code(path)
    found = BROWSER_GLOBALS.findall(code)
    assert not found, f"{name} uses {sorted(set(found))}"
    for spec in IMPORT.findall(path.read_text()):
        imported = (path.parent / spec).resolve().relative_to(JS).as_posix()
        assert imported in PURE, f"{name} imports {imported}, which is not pure"


def test_there_are_node_tests():
    assert len(NODE_TESTS) >= 5


@pytest.mark.parametrize("spec", NODE_TESTS, ids=lambda p: p.name)
def test_node(spec):
    node = shutil.which("node")
    if node is None:
        pytest.skip("node is not installed: the pure modules' tests need it (apt-get install nodejs)")
    r = subprocess.run([node, "--test", str(spec)], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout[-6000:] + r.stderr[-2000:]
    assert re.search(r"^# pass [1-9]", r.stdout, re.M) and re.search(r"^# fail 0$", r.stdout, re.M), r.stdout[-3000:]
