"""The floors of ARCHITECTURE.md, no import circle, and the shape of what hrsm ships."""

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
    "tables": 1,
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


# --------------------------------------------------------------------------------------------
# the module import graph, function-level imports included
# --------------------------------------------------------------------------------------------
ROOT = Path(hrsm.__file__).parent


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(path): path for path in sorted(ROOT.rglob("*.py"))}


def _imported(node: ast.AST, modules: dict[str, Path]) -> list[str]:
    """The hrsm modules an import statement loads (``from a import b``: ``a.b`` if a module)."""
    names: list[str] = []
    if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
    elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
        names = [
            f"{node.module}.{alias.name}"
            if f"{node.module}.{alias.name}" in modules
            else node.module
            for alias in node.names
        ]
    return [name for name in names if name in modules]


def import_graph() -> dict[str, set[str]]:
    """Each hrsm module -> the hrsm modules it imports (at module level or in a function).

    Every import counts, a package ``__init__``'s re-exports included: no exception is needed
    (no module imports its own package's ``__init__``). ``import hrsm.a.b`` is an edge to
    ``hrsm.a.b`` only, not to the ``hrsm.a`` that Python initialises first.
    """
    modules = _modules()
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            for target in _imported(node, modules):
                if target != name:
                    graph[name].add(target)
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph[node]):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(components)


def test_import_graph_sees_function_level_imports() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert import_cycles(graph) == [["a", "b", "c"]]
    source = "def f():\n    from hrsm.study import report\n"
    modules = {"hrsm.study": ROOT, "hrsm.study.report": ROOT}
    nodes = list(ast.walk(ast.parse(source)))
    assert [t for node in nodes for t in _imported(node, modules)] == ["hrsm.study.report"]


def test_no_import_cycle_among_hrsm_modules() -> None:
    cycles = import_cycles(import_graph())
    assert not cycles, "modules importing each other (imports inside functions included):\n" + (
        "\n".join(" <-> ".join(cycle) for cycle in cycles)
    )


# --------------------------------------------------------------------------------------------
# what the library ships
# --------------------------------------------------------------------------------------------
#: Positional parameters a function may take (``self``/``cls`` and keyword-only ones aside).
MAX_POSITIONAL = 8


def _functions() -> list[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]]:
    found = []
    for path in sorted(ROOT.rglob("*.py")):
        relative = path.relative_to(ROOT.parent).as_posix()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                found.append((f"{relative}:{node.lineno}", node))
    return found


def _is_cli_command(where: str, node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    """A typer command of ``hrsm/cli.py`` (``@app.command()``): its parameters are options."""
    if not where.startswith("hrsm/cli.py:"):
        return False
    return any(
        isinstance(d, ast.Call) and isinstance(d.func, ast.Attribute) and d.func.attr == "command"
        for d in node.decorator_list
    )


def _positional(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    names = [a.arg for a in node.args.posonlyargs + node.args.args]
    return len(names) - (1 if names and names[0] in ("self", "cls") else 0)


def test_no_reference_twin_ships_in_hrsm() -> None:
    """The numpy form of a compiled law lives in tests/reference/, not in the library."""
    found = [
        f"{where} {node.name}" for where, node in _functions() if node.name.endswith("_reference")
    ]
    assert not found, "functions named *_reference in hrsm/ (move them to tests/reference/):\n" + (
        "\n".join(found)
    )


def test_no_function_takes_more_than_eight_positional_parameters() -> None:
    found = [
        f"{where} {node.name}: {_positional(node)}"
        for where, node in _functions()
        if _positional(node) > MAX_POSITIONAL and not _is_cli_command(where, node)
    ]
    assert not found, (
        f"functions with more than {MAX_POSITIONAL} positional parameters (pass a Params/Work "
        "NamedTuple or make options keyword-only):\n" + "\n".join(found)
    )


#: The user-facing names of hrsm.control: controllers, their configs, the contract.
MAX_CONTROL_EXPORTS = 30
#: Lines of hrsm/control/ (docstrings and comments included): 9,500 was the [design] round's
#: bound (issue 26: 12.5k before, 9.37k after); [gentle] (issue 27) added three options to the
#: segment law (the target impedance, skin damping, the full-mass projector: ~380 lines).
MAX_CONTROL_LINES = 9800


def test_control_exports_only_the_user_facing_names() -> None:
    import hrsm.control

    names = hrsm.control.__all__
    assert len(names) <= MAX_CONTROL_EXPORTS, (
        f"hrsm.control exports {len(names)} names (at most {MAX_CONTROL_EXPORTS}): {names}"
    )


def test_control_package_size() -> None:
    lines = sum(
        len(path.read_text(encoding="utf-8").splitlines())
        for path in (ROOT / "control").rglob("*.py")
    )
    assert lines <= MAX_CONTROL_LINES, (
        f"hrsm/control/ has {lines} lines (at most {MAX_CONTROL_LINES})"
    )
