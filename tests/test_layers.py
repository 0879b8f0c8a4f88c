"""Packages follow the model's layers: imports point down only (docs/model.md §1)."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "varauto"
LAYERS = ("maps", "rendering", "control", "supervisor", "smdp", "learning", "commands",
          "experiments", "benchmarks", "interfaces")  # fmt: skip
EXCEPTIONS = {("benchmarks/web.py", "interfaces")}
"""The documented exception: the web benchmark measures the web app."""


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return {name.split(".")[1] for name in found if name.startswith("varauto.") and "." in name}


def test_every_module_imports_only_its_own_layer_or_those_below() -> None:
    upward = set()
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE)
        if len(rel.parts) < 2:
            continue
        layer = rel.parts[0]
        assert layer in LAYERS, f"{rel}: a package outside the layers"
        for dep in _imports(path) & set(LAYERS):
            if LAYERS.index(dep) > LAYERS.index(layer):
                upward.add((rel.as_posix(), dep))
    assert upward == EXCEPTIONS
