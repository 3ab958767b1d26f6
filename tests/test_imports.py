"""Every import of the project's own modules resolves, the ones inside functions included (a module that
moved leaves no lazy import pointing at its old place)."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("handposture", "robots", "servo")


def _imports():
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            pkg = parts if parts[-1] == "__init__" else parts[:-1]
            pkg = tuple(p for p in pkg if p != "__init__")
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom):
                    base = list(pkg[: len(pkg) - node.level + 1]) if node.level else []
                    name = ".".join(base + ([node.module] if node.module else []))
                    if name.split(".")[0] in PACKAGES:
                        yield f"{path.relative_to(ROOT)}:{node.lineno}", name, [a.name for a in node.names]


def test_every_import_of_the_project_resolves():
    broken = []
    for where, module, names in _imports():
        try:
            mod = importlib.import_module(module)
            for name in names:
                if name != "*" and not hasattr(mod, name):
                    importlib.import_module(f"{module}.{name}")  # a submodule
        except ImportError as exc:
            broken.append(f"{where}: {exc}")
    assert not broken, "\n".join(broken)
