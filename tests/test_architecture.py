"""The floors of ARCHITECTURE.md: no hrsm package imports one on its own floor or above."""

from __future__ import annotations

import ast
from pathlib import Path

import hrsm

#: Floor of each top-level unit of hrsm (ARCHITECTURE.md); a unit may import lower floors only
#: (and itself).
FLOORS = {
    "errors": 0,
    "validation": 1,
    "urdf_limits": 1,
    "jit": 1,
    "params": 2,
    "primitives": 2,
    "geometry": 3,
    "interface": 3,
    "model": 4,
    "kane": 4,
    "contact": 5,
    "control": 5,
    "sim": 6,
    "analysis": 7,
    "viz": 7,
    "scenarios": 8,
    "sweep": 9,
    "tune": 10,
    "study": 11,
    "cli": 12,
    "__main__": 13,
}


def _unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_imports_only_go_down_the_floors() -> None:
    root = Path(hrsm.__file__).parent
    wrong = []
    for path in sorted(root.rglob("*.py")):
        relative = path.relative_to(root.parent).with_suffix("")
        if relative.parts == ("hrsm", "__init__"):
            continue  # the package root re-exports the public names
        source = relative.parts[1]
        floor = FLOORS[source]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            for name in names:
                if not name.startswith("hrsm."):
                    continue
                target = _unit(name)
                if target != source and FLOORS[target] >= floor:
                    wrong.append(f"{'.'.join(relative.parts)} imports {name}")
    assert not wrong, "imports against the floors:\n" + "\n".join(wrong)
