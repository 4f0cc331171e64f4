"""Shared state reaches the routes through deps.py only (issue 26): no module of panotrack.app
reads `app.state` (`request.app.state`, `ws.app.state`, `app.state`) except main.py, which fills
it in the app's lifespan, and deps.py, which hands it out."""
from __future__ import annotations

import ast
from pathlib import Path

APP = Path(__file__).resolve().parents[3] / "app"
ALLOWED = {APP / "server" / "main.py", APP / "server" / "deps.py"}


def state_reads(path: Path) -> list[int]:
    """Lines of `<...>.app.state` or `app.state` in a module."""
    lines = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Attribute) and node.attr == "state":
            owner = node.value
            if (isinstance(owner, ast.Name) and owner.id == "app") or (isinstance(owner, ast.Attribute) and owner.attr == "app"):
                lines.append(node.lineno)
    return sorted(lines)


def test_the_rule_sees_every_way_of_reaching_app_state(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("a = request.app.state.sessions\nb = ws.app.state\nc = app.state.panel\nd = app.settings.state\n")
    assert state_reads(probe) == [1, 2, 3]


def test_no_module_but_main_and_deps_reads_app_state():
    offenders = {str(p.relative_to(APP.parent)): state_reads(p) for p in sorted(APP.rglob("*.py")) if p not in ALLOWED}
    assert {k: v for k, v in offenders.items() if v} == {}
