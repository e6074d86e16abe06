"""The subpackages import one way: each only from those before it in LAYERS."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "handmodel"

#: The import order of the README's Architecture section (private modules first).
LAYERS = (
    "description",
    "terms",
    "model",
    "estimation",
    "designs",
    "sim",
    "sensing",
    "modelfile",
    "viz",
    "paper",
    "cli",
)


def _imports() -> list[tuple[str, str, str]]:
    """(importing subpackage, imported subpackage, where) for every relative import."""
    out = []
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        is_pkg = parts[-1] == "__init__"
        mod = parts[:-1] if is_pkg else parts
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if not (isinstance(node, ast.ImportFrom) and node.level):
                continue
            base = list(mod) if is_pkg else list(mod[:-1])
            base = base[: len(base) - node.level + 1]
            target = base + (node.module.split(".") if node.module else [])
            names = [[*target, a.name] for a in node.names] if not node.module else [target]
            for t in names:
                if len(mod) > 1 and len(t) > 1:
                    out.append((mod[1], t[1], f"{path.name}:{node.lineno}"))
    return out


def test_subpackages_import_one_way():
    rank = {name: k for k, name in enumerate(LAYERS)}
    upward = [
        f"{src} imports {dst} ({where})"
        for src, dst, where in _imports()
        if src in rank and dst in rank and rank[dst] > rank[src]
    ]
    assert not upward, "imports against the layer order:\n" + "\n".join(upward)


def test_every_subpackage_has_a_layer():
    subpackages = {p.parent.name for p in PACKAGE.glob("*/__init__.py")}
    assert subpackages <= set(LAYERS) | {"data"}, subpackages - set(LAYERS)
