"""scripts/check_sizes.py: long modules, import cycles and long functions on small synthetic trees."""

import importlib.util
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
_spec = importlib.util.spec_from_file_location("check_sizes", ROOT / "scripts" / "check_sizes.py")
check_sizes = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(check_sizes)


def _tree(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return root


def _lines(n: int) -> str:
    return "".join(f"X{i} = {i}\n" for i in range(n))


def _function(name: str, body_lines: int, def_comment: str = "", docstring_lines: int = 0) -> str:
    doc = ['    """Doc.', *["    more" for _ in range(docstring_lines)], '    """'] if docstring_lines else []
    body = [f"    y{i} = {i}" for i in range(body_lines)]
    return "\n".join([f"def {name}():{def_comment}", *doc, *body]) + "\n"


def _run(root: Path, *args: str) -> int:
    return check_sizes.main(["--root", str(root), "--packages", "pa,pb", *args])


def test_a_module_over_the_limit_is_listed_with_its_line_count(tmp_path):
    limit = check_sizes.MODULE_LIMIT
    _tree(tmp_path, {"pa/__init__.py": "", "pa/big.py": _lines(limit + 1), "pa/ok.py": _lines(limit)})
    modules = check_sizes.load_modules(tmp_path, ["pa"])
    assert check_sizes.long_modules(modules) == [("pa.big", limit + 1)]


@pytest.mark.parametrize(
    "name, text, exempt",
    [
        ("pa/_kernels.py", "import numba\n", True),
        ("pa/grid_kernels.py", "from numba import njit\n", True),
        ("pa/solver.py", 'import numba\nSIZE_EXEMPT = "numba kernels"\n', True),
        ("pa/solver.py", "import numba\n", False),  # numba alone is no exemption
        ("pa/_kernels.py", "import numpy\n", False),  # a kernel name without numba neither
        ("pa/solver.py", 'SIZE_EXEMPT = "numba kernels"\n', False),  # nor the marker without numba
        ("pa/solver.py", 'import numba\nSIZE_EXEMPT = "fast code"\n', False),  # nor another marker
    ],
)
def test_only_numba_kernel_modules_are_exempt(tmp_path, name, text, exempt):
    _tree(tmp_path, {"pa/__init__.py": "", name: text + _lines(check_sizes.MODULE_LIMIT + 5)})
    listed = check_sizes.long_modules(check_sizes.load_modules(tmp_path, ["pa"]))
    assert (listed == []) is exempt


def test_a_cycle_through_a_lazy_import_is_found_across_packages(tmp_path):
    _tree(tmp_path, {
        "pa/__init__.py": "",
        "pa/evaluate.py": "def main():\n    from pb.common import helper\n",
        "pb/__init__.py": "",
        "pb/common.py": "import pa.evaluate\n\ndef helper():\n    pass\n",
        "pb/leaf.py": "from pb import common\n",
    })  # fmt: skip
    graph = check_sizes.import_graph(check_sizes.load_modules(tmp_path, ["pa", "pb"]))
    assert graph["pb.leaf"] == {"pb.common"}  # ``from pkg import module`` is an edge to the module
    assert check_sizes.cycles(graph) == [["pa.evaluate", "pb.common", "pa.evaluate"]]
    assert check_sizes.cycles(check_sizes.package_graph(graph)) == [["pa", "pb", "pa"]]


def test_relative_imports_resolve_and_type_checking_imports_do_not_count(tmp_path):
    _tree(tmp_path, {
        "pa/__init__.py": "",
        "pa/a.py": "from . import b\n",
        "pa/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pa.a import A\n",
        "pa/sub/__init__.py": "from ..b import X\n",
    })  # fmt: skip
    graph = check_sizes.import_graph(check_sizes.load_modules(tmp_path, ["pa"]))
    assert graph["pa.a"] == {"pa.b"} and graph["pa.sub"] == {"pa.b"} and graph["pa.b"] == set()
    assert check_sizes.cycles(graph) == []
    _tree(tmp_path, {"pa/b.py": "import pa.sub\n", "pa/sub/__init__.py": "from ..a import X\n"})
    graph = check_sizes.import_graph(check_sizes.load_modules(tmp_path, ["pa"]))
    assert check_sizes.cycles(graph) == [["pa.a", "pa.b", "pa.sub", "pa.a"]]


def test_a_long_function_needs_a_long_reason_and_its_docstring_does_not_count(tmp_path):
    limit = check_sizes.FUNCTION_LIMIT
    _tree(tmp_path, {"pa/__init__.py": "", "pa/m.py": "\n".join([
        _function("too_long", limit),  # def line + limit body lines
        _function("at_limit", limit - 1, docstring_lines=30),
        _function("with_reason", limit + 10, def_comment="  # long: one table of cases"),
        _function("empty_reason", limit + 10, def_comment="  # long:"),
        "class C:\n" + textwrap.indent(_function("method", limit + 1), "    "),
    ])})  # fmt: skip
    found = check_sizes.long_functions(check_sizes.load_modules(tmp_path, ["pa"]))
    assert [(f.name, f.lines) for f in found] == [
        ("empty_reason", limit + 11), ("C.method", limit + 2), ("too_long", limit + 1),
    ]  # fmt: skip


def test_a_long_reason_on_the_first_body_line_counts(tmp_path):
    body = "\n".join(f"    y{i} = {i}" for i in range(check_sizes.FUNCTION_LIMIT + 3))
    source = f"def f(\n    a,\n):\n    # long: the cases read best in one place\n{body}\n"
    _tree(tmp_path, {"pa/__init__.py": "", "pa/m.py": source})
    assert check_sizes.long_functions(check_sizes.load_modules(tmp_path, ["pa"])) == []


def test_strict_exits_1_only_when_something_is_found_and_the_table_is_printed(tmp_path, capsys):
    _tree(tmp_path, {"pa/__init__.py": "", "pa/m.py": "X = 1\n", "pb/__init__.py": ""})
    assert _run(tmp_path, "--strict") == 0
    assert "0 over" in capsys.readouterr().out
    _tree(tmp_path, {"pa/m.py": "import pb\n", "pb/__init__.py": "import pa.m\n"})
    assert _run(tmp_path) == 0
    assert _run(tmp_path, "--strict") == 1
    out = capsys.readouterr().out
    assert "pa.m -> pb -> pa.m" in out and "1 module cycles" in out


def test_the_project_checks_run_and_print_every_section(capsys):
    assert check_sizes.main([]) == 0
    out = capsys.readouterr().out
    for title in ("Modules over", "Import cycles between packages", "Import cycles between modules",
                  "Functions over"):  # fmt: skip
        assert title in out
