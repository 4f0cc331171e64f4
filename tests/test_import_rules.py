"""The architecture's import rules, read from the source with ast (DESIGN.md, "Layout"):

- `pipeline` never imports `app` (the library does not know its applications);
- no `pipeline` module outside `pipeline/scenes/` imports `pipeline.scenes` (the demo data is not
  part of the method);
- `app.server` never imports `app.bench` (the server ships without its benchmarks);
- no module imports another module's private (underscore) names.

Every import counts, also the ones inside functions.
"""
from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("pipeline", "app")  # folders of the repository, installed as panotrack.pipeline and panotrack.app


@dataclass(frozen=True)
class Import:
    module: str  # the importing module, e.g. "panotrack.pipeline.runner"
    target: str  # the imported module, absolute, e.g. "panotrack.pipeline.tracking.tracker"
    names: tuple[str, ...]  # names taken from it (`from target import a, b`); () for `import target`
    line: int

    def __str__(self) -> str:
        return f"{self.module}:{self.line} imports {self.target}" + (f" ({', '.join(self.names)})" if self.names else "")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(["panotrack"] + (parts[:-1] if parts[-1] == "__init__" else parts))


def is_module(name: str) -> bool:
    parts = name.split(".")
    if parts[0] != "panotrack" or len(parts) < 2:
        return False
    rel = Path(*parts[1:])
    return (ROOT / rel).with_suffix(".py").is_file() or (ROOT / rel / "__init__.py").is_file()


def imports_of(path: Path) -> list[Import]:
    module = module_name(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out += [Import(module, a.name, (), node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            names = tuple(a.name for a in node.names)
            out.append(Import(module, target, names, node.lineno))
            # `from package import submodule` imports the submodule too
            out += [Import(module, f"{target}.{n}", (), node.lineno) for n in names if is_module(f"{target}.{n}")]
    return out


def all_imports() -> list[Import]:
    return [imp for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py")) for imp in imports_of(p)]


def within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def test_the_reader_sees_relative_lazy_and_submodule_imports():
    found = {(i.module, i.target) for i in all_imports()}
    assert ("panotrack.pipeline.runner", "panotrack.pipeline.tracking.tracker") in found  # from .tracking.tracker import ...
    assert ("panotrack.pipeline.scenes.cache", "panotrack.pipeline.detection.model_store") in found  # from ..detection import model_store
    assert ("panotrack.app.commands.track", "panotrack.pipeline.runner") in found  # inside a function


def test_pipeline_never_imports_app():
    bad = [str(i) for i in all_imports() if within(i.module, "panotrack.pipeline") and within(i.target, "panotrack.app")]
    assert bad == []


def test_only_the_scenes_import_the_scenes():
    bad = [str(i) for i in all_imports()
           if within(i.module, "panotrack.pipeline") and not within(i.module, "panotrack.pipeline.scenes") and within(i.target, "panotrack.pipeline.scenes")]
    assert bad == []


def test_the_server_never_imports_the_benchmarks():
    bad = [str(i) for i in all_imports() if within(i.module, "panotrack.app.server") and within(i.target, "panotrack.app.bench")]
    assert bad == []


def test_no_module_imports_private_names_of_another():
    bad = [str(i) for i in all_imports()
           if within(i.target, "panotrack.pipeline") or within(i.target, "panotrack.app")
           for n in i.names if n.startswith("_") and not n.startswith("__")]
    assert bad == []
