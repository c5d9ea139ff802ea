"""Prints the project's size and layering checks: long modules, import cycles, long functions.

    python scripts/check_sizes.py [--strict] [--root DIR] [--packages envs,baseline,...]

Three checks over the Python files of the packages (``ast`` only: nothing is imported):

* **Modules over** ``MODULE_LIMIT`` **lines.** Numba kernel modules are exempt: a module that imports
  ``numba`` and is named ``_kernel.py``, ``_kernels.py`` or ``*_kernels.py``, or has the module-level
  marker ``SIZE_EXEMPT = "numba kernels"``.
* **Import cycles** between the packages' modules, and between the top-level packages. Every
  ``import`` and ``from ... import`` counts, inside functions too (a lazy import is still a layer
  that depends on another), except those under ``if TYPE_CHECKING:``.
* **Functions over** ``FUNCTION_LIMIT`` **lines** (from the ``def`` line to the last line, the docstring
  left out) without a ``# long: <reason>`` comment on a line of the signature or on the line of the
  body's first statement.

It prints one table per check and a summary line. The exit status is 0, or 1 with ``--strict`` when
any check found something: CI runs it without ``--strict`` to print the table.
"""

from __future__ import annotations

import argparse
import ast
import io
import re
import sys
import tokenize
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import NamedTuple

MODULE_LIMIT = 700
"""Lines above which a module is too long (numba kernel modules exempt)."""
FUNCTION_LIMIT = 60
"""Lines (docstring excluded) above which a function needs a ``# long:`` reason."""
PACKAGES = ("envs", "baseline", "evaluation", "agents", "benchmarks")
"""The project's top-level packages whose modules are checked."""
EXEMPT_MARKER = "numba kernels"
"""The value of a module-level ``SIZE_EXEMPT`` that exempts a numba module from the module limit."""
_KERNEL_NAME = re.compile(r"(^|_)kernels?\.py$")
_LONG_REASON = re.compile(r"#\s*long:\s*\S")


class Module(NamedTuple):
    """One parsed module.

    Attributes:
        name: dotted name (``baseline.planning.planner``; a package's ``__init__`` is the package).
        path: the file.
        lines: its line count.
        tree: its syntax tree.
        source: its text.
    """

    name: str
    path: Path
    lines: int
    tree: ast.Module
    source: str


class LongFunction(NamedTuple):
    """A function over the limit without a ``# long:`` reason.

    Attributes:
        module: the module's dotted name.
        name: the function's qualified name (``Class.method``).
        line: its ``def`` line.
        lines: its length, docstring excluded.
    """

    module: str
    name: str
    line: int
    lines: int


def load_modules(root: Path, packages: Sequence[str]) -> dict[str, Module]:
    """Parses every ``.py`` file under ``root/PACKAGE`` for each package.

    Args:
        root: the project's root directory.
        packages: top-level package directories under it (missing ones are skipped).

    Returns:
        The modules by dotted name.
    """
    modules: dict[str, Module] = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            source = path.read_text(encoding="utf-8")
            name = ".".join(parts)
            modules[name] = Module(name, path, len(source.splitlines()), ast.parse(source), source)
    return modules


def _imports_numba(tree: ast.Module) -> bool:
    """Whether a module imports ``numba`` anywhere."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "numba" for a in node.names):
            return True
        top = (node.module or "").split(".")[0] if isinstance(node, ast.ImportFrom) else ""
        if top == "numba" and node.level == 0:
            return True
    return False


def _has_exempt_marker(tree: ast.Module) -> bool:
    """Whether a module assigns ``SIZE_EXEMPT = "numba kernels"`` at module level."""
    for node in tree.body:
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign):
            targets = [node.target]
        else:
            continue
        named = any(isinstance(t, ast.Name) and t.id == "SIZE_EXEMPT" for t in targets)
        if named and isinstance(node.value, ast.Constant) and node.value.value == EXEMPT_MARKER:
            return True
    return False


def is_kernel_module(module: Module) -> bool:
    """Whether a module is exempt from the module limit as numba kernels."""
    if not _imports_numba(module.tree):
        return False
    return bool(_KERNEL_NAME.search(module.path.name)) or _has_exempt_marker(module.tree)


def long_modules(modules: dict[str, Module], limit: int = MODULE_LIMIT) -> list[tuple[str, int]]:
    """The modules over ``limit`` lines, kernel modules left out, longest first."""
    found = [(m.name, m.lines) for m in modules.values() if m.lines > limit and not is_kernel_module(m)]
    return sorted(found, key=lambda item: (-item[1], item[0]))


def _type_checking_nodes(tree: ast.Module) -> set[int]:
    """The ids of the nodes under an ``if TYPE_CHECKING:`` (or ``typing.TYPE_CHECKING``) block."""
    skipped: set[int] = set()
    for node in ast.walk(tree):
        test = getattr(node, "test", None)
        if isinstance(node, ast.If) and (
            (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
            or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
        ):
            skipped.update(id(child) for stmt in node.body for child in ast.walk(stmt))
    return skipped


def _resolve_relative(module: Module, node: ast.ImportFrom) -> str:
    """The absolute module a relative ``from . import`` names."""
    package = module.name.split(".")
    if module.path.name != "__init__.py":
        package = package[:-1]
    base = package[: len(package) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def import_graph(modules: dict[str, Module]) -> dict[str, set[str]]:
    """Each module's imports of other modules of the set (edges of the import graph).

    ``from pkg import name`` is an edge to ``pkg.name`` when that is a module of the set, else to
    ``pkg``; ``import a.b.c`` is an edge to the longest prefix that is a module of the set.
    """
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for module in modules.values():
        skipped = _type_checking_nodes(module.tree)
        for node in ast.walk(module.tree):
            if id(node) in skipped:
                continue
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve_relative(module, node) if node.level else (node.module or "")
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
            for target in targets:
                parts = target.split(".")
                while parts and ".".join(parts) not in modules:
                    parts.pop()
                if parts and ".".join(parts) != module.name:
                    graph[module.name].add(".".join(parts))
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle per strongly connected component of more than one node, as a closed path.

    Args:
        graph: edges by node.

    Returns:
        Each component's cycle ``[a, b, ..., a]`` (starting at its smallest node), sorted.
    """
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def connect(node: str) -> None:  # Tarjan's algorithm
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in sorted(graph.get(node, ())):
            if succ not in index:
                connect(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = set()
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.add(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(component)

    for node in sorted(graph):
        if node not in index:
            connect(node)
    return sorted(_cycle_in(graph, component) for component in components)


def _cycle_in(graph: dict[str, set[str]], component: set[str]) -> list[str]:
    """A shortest cycle through the component's smallest node (breadth-first, inside the component)."""
    start = min(component)
    parents: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for node in frontier:
            for succ in sorted(graph[node] & component):
                if succ == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(parents[path[-1]])
                    return [*reversed(path), start]
                if succ not in parents:
                    parents[succ] = node
                    nxt.append(succ)
        frontier = nxt
    raise AssertionError("a strongly connected component always has a cycle")


def package_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The import graph between top-level packages (``a.x`` imports ``b.y``: an edge ``a`` -> ``b``)."""
    packages: dict[str, set[str]] = {}
    for node, succs in graph.items():
        top = node.split(".")[0]
        packages.setdefault(top, set()).update(s.split(".")[0] for s in succs if s.split(".")[0] != top)
    return packages


def _comment_lines(source: str) -> dict[int, str]:
    """The comments of a module by line."""
    comments: dict[int, str] = {}
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            comments[token.start[0]] = token.string
    return comments


def long_functions(modules: dict[str, Module], limit: int = FUNCTION_LIMIT) -> list[LongFunction]:
    """The functions and methods over ``limit`` lines (docstring excluded) without a ``# long:`` reason."""
    found: list[LongFunction] = []
    for module in modules.values():
        comments = _comment_lines(module.source)

        def visit(node: ast.AST, prefix: str, module: Module = module, comments: dict = comments) -> None:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, ast.ClassDef):
                    visit(child, f"{prefix}{child.name}.")
                elif isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                    length = child.end_lineno - child.lineno + 1
                    first = child.body[0]
                    if ast.get_docstring(child, clean=False) is not None:
                        length -= first.end_lineno - first.lineno + 1
                    marked = range(child.lineno, first.lineno + 1)  # the signature and the first statement
                    reason = any(_LONG_REASON.match(comments.get(line, "")) for line in marked)
                    if length > limit and not reason:
                        found.append(LongFunction(module.name, prefix + child.name, child.lineno, length))
                    visit(child, f"{prefix}{child.name}.")
                else:
                    visit(child, prefix)

        visit(module.tree, "")
    return sorted(found, key=lambda f: (-f.lines, f.module, f.line))


def _print_table(title: str, header: Sequence[str], rows: Iterable[Sequence[object]]) -> None:
    """Prints a fixed-width table under its title (or "none")."""
    rows = [[str(c) for c in row] for row in rows]
    print(title)
    if not rows:
        print("  none\n")
        return
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    for row in [list(header), ["-" * w for w in widths], *rows]:
        print("  " + "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())
    print()


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point; returns the exit status."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--strict", action="store_true", help="exit 1 when any check finds something")
    p.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1], help="project root")
    p.add_argument("--packages", default=",".join(PACKAGES), help="comma-separated top-level packages")
    args = p.parse_args(argv)
    modules = load_modules(args.root, [s for s in args.packages.split(",") if s])
    graph = import_graph(modules)
    big = long_modules(modules)
    module_cycles = cycles(graph)
    package_cycles = cycles(package_graph(graph))
    functions = long_functions(modules)
    _print_table(f"Modules over {MODULE_LIMIT} lines (numba kernel modules exempt)", ["module", "lines"], big)
    _print_table("Import cycles between packages", ["cycle"], [[" -> ".join(c)] for c in package_cycles])
    _print_table("Import cycles between modules", ["cycle"], [[" -> ".join(c)] for c in module_cycles])
    _print_table(
        f"Functions over {FUNCTION_LIMIT} lines without a '# long: <reason>' comment",
        ["function", "line", "lines"],
        [[f"{f.module}.{f.name}", f.line, f.lines] for f in functions],
    )
    found = len(big) + len(package_cycles) + len(module_cycles) + len(functions)
    print(
        f"{len(modules)} modules: {len(big)} over {MODULE_LIMIT} lines, {len(package_cycles)} package "
        f"cycles, {len(module_cycles)} module cycles, {len(functions)} functions over {FUNCTION_LIMIT} lines"
    )
    return 1 if args.strict and found else 0


if __name__ == "__main__":
    sys.exit(main())
