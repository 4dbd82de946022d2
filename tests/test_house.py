"""The house's rules, checked on the source: file and function sizes, no import cycle at the module or the package
level, agents importing nothing of evaluation or training, no test tool in the package."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: the most lines a file of the package may have, and a function outside the numba kernels
MAX_FILE_LINES = 500
MAX_FUNCTION_LINES = 80
#: the package's two source trees and the names they install as (agents/ installs as rcforce_gym.agents)
TREES = {"rcforce_gym": ROOT / "rcforce_gym", "rcforce_gym.agents": ROOT / "agents"}
#: the layers that sit below every other: the core (rcforce_gym's own modules) is one package here
CORE = "rcforce_gym"


def _modules() -> dict[str, Path]:
    """Every module of the package by its dotted name."""
    out = {}
    for prefix, tree in TREES.items():
        for path in sorted(tree.rglob("*.py")):
            if path.is_symlink() or any(p.is_symlink() for p in path.parents if tree in p.parents):
                continue
            parts = list(path.relative_to(tree).with_suffix("").parts)
            if prefix == "rcforce_gym" and parts and parts[0] == "agents":
                continue  # a link to agents/ in a worktree
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([prefix, *parts])] = path
    return out


MODULES = _modules()


def _is_kernel(node: ast.FunctionDef) -> bool:
    """A numba kernel: decorated with the project's jit (or numba's)."""
    for d in node.decorator_list:
        target = d.func if isinstance(d, ast.Call) else d
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        if name in ("jit", "njit"):
            return True
    return False


def _imports(name: str, path: Path) -> set[str]:
    """The package's modules that a module imports, at any depth of its code (a function's import too)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    # an import only for the type checker is no dependency at run time
    typing_only = {id(n) for block in ast.walk(tree) if isinstance(block, ast.If) and "TYPE_CHECKING" in ast.unparse(
        block.test) for stmt in block.body for n in ast.walk(stmt)}  # fmt: skip
    found = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join([*anchor, base]) if base else ".".join(anchor)
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in MODULES:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def _package_of(module: str) -> str:
    """A module's package: its subpackage of rcforce_gym, or the core for rcforce_gym's own modules."""
    parts = module.split(".")
    if len(parts) == 1 or MODULES[module].name != "__init__.py" and len(parts) == 2:
        return CORE
    return ".".join(parts[:2])


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the graph, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_trees_are_found():
    assert {"rcforce_gym.env", "rcforce_gym.agents.analytic", "rcforce_gym.evaluation.cli"} <= set(MODULES)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_file_is_over_its_limit(module):
    lines = MODULES[module].read_text().count("\n")
    assert lines <= MAX_FILE_LINES, f"{MODULES[module].relative_to(ROOT)}: {lines} lines (at most {MAX_FILE_LINES})"


def test_no_function_is_over_its_limit_outside_the_kernels():
    long = []
    for path in MODULES.values():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and not _is_kernel(node):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({length} lines)")
    assert not long, long


def test_the_checks_see_a_long_function_and_a_kernel():
    source = "def f():\n" + "    x = 1\n" * 90 + "\n@jit(cache=True)\ndef k():\n" + "    x = 1\n" * 90
    nodes = [n for n in ast.walk(ast.parse(source)) if isinstance(n, ast.FunctionDef)]
    assert [(n.name, _is_kernel(n), n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES) for n in nodes] == [
        ("f", False, True),
        ("k", True, True),
    ]


def test_no_import_cycle_between_modules():
    graph = {m: _imports(m, p) for m, p in MODULES.items()}
    # a package's __init__ importing its own submodules is how a package is read, not a cycle
    for m, targets in graph.items():
        if MODULES[m].name == "__init__.py":
            targets.difference_update({t for t in targets if t.startswith(m + ".")})
    assert _cycle(graph) is None, _cycle(graph)


def test_no_import_cycle_between_packages():
    graph: dict[str, set[str]] = {}
    for m, p in MODULES.items():
        source = _package_of(m)
        graph.setdefault(source, set()).update(_package_of(t) for t in _imports(m, p) if _package_of(t) != source)
    assert _cycle(graph) is None, _cycle(graph)


def test_the_cycle_finder_finds_one():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_agents_import_nothing_of_the_evaluation_or_training():
    above = ("rcforce_gym.evaluation", "rcforce_gym.training", "rcforce_gym.outputs", "rcforce_gym.running",
             "rcforce_gym.measurement", "rcforce_gym.protocol", "rcforce_gym.policies", "rcforce_gym.tuning",
             "rcforce_gym.ceiling")  # fmt: skip
    bad = {m: sorted(t for t in _imports(m, p) if t.startswith(above))
           for m, p in MODULES.items() if m.startswith("rcforce_gym.agents")}  # fmt: skip
    assert not {m: t for m, t in bad.items() if t}


def test_no_test_tool_in_the_package():
    users = [m for m, p in MODULES.items() if any(
        isinstance(n, ast.Import | ast.ImportFrom) and any(
            (a.name if isinstance(n, ast.Import) else (n.module or "")).split(".")[0] in ("unittest", "pytest")
            for a in n.names)
        for n in ast.walk(ast.parse(p.read_text())))]  # fmt: skip
    assert not users, users


def test_the_wheel_lists_every_package_of_the_trees():
    """pyproject's explicit package list holds every folder with an __init__.py (a missing one is left out of the
    wheel: the slow tier's install test would find it, this one at once)."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    packages = {m for m, p in MODULES.items() if p.name == "__init__.py"}
    assert packages == listed, (sorted(packages - listed), sorted(listed - packages))
