"""The README's quickstart runs as written."""

import re
from pathlib import Path

README = Path(__file__).parents[1] / "README.md"


def test_quickstart_runs_as_written(capsys):
    text = README.read_text()
    block = re.search(r"<!-- quickstart:begin -->\s*```python\n(.*?)```", text, re.S)
    assert block is not None, "README has no quickstart block"
    code = block.group(1)
    assert len(code.strip().splitlines()) <= 10
    exec(compile(code, "README quickstart", "exec"), {})
    out = capsys.readouterr().out
    assert "(240, 320, 3)" in out


def _canonical(name: str) -> str:
    """A distribution name as pip compares them (PEP 503)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def test_the_set_up_pins_every_declared_dependency_and_the_installed_versions_match():
    # Episodes are chaotic: a new release of any numerical package changes the benchmarks' outcomes,
    # so the set-up installs the versions the README's figures were measured with.
    from importlib.metadata import version

    from benchmarks.common import NUMERICAL_PACKAGES

    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        tomllib = None
    root = Path(__file__).parents[1]
    pins = {}
    for line in (root / "scripts" / "constraints.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, pinned = line.partition("==")
            assert pinned, f"constraints.txt: {line!r} is not NAME==VERSION"
            pins[_canonical(name)] = pinned
    assert "-c scripts/constraints.txt" in (root / "scripts" / "setup.sh").read_text()
    if tomllib is not None:
        project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
        declared = list(project["dependencies"])
        for extra in project["optional-dependencies"].values():
            declared += extra
        for requirement in declared:
            name = _canonical(re.split(r"[<>=!~ \[]", requirement, maxsplit=1)[0])
            assert name in pins, f"{name} is declared in pyproject.toml but not pinned"
    for name in NUMERICAL_PACKAGES:
        assert version(name).split("+")[0] == pins[name], (name, version(name), pins[name])


def test_benchmark_json_records_the_cpu_and_the_numerical_packages(tmp_path):
    import json
    from importlib.metadata import version

    from benchmarks.common import NUMERICAL_PACKAGES, write_json

    path = tmp_path / "figures.json"
    write_json(path, {"x": 1.5})
    record = json.loads(path.read_text())
    assert record["x"] == 1.5
    machine = record["machine"]
    assert machine["cores"] >= 1 and isinstance(machine["cpu"], str)
    assert set(machine["packages"]) == set(NUMERICAL_PACKAGES)
    assert machine["packages"]["mujoco"] == version("mujoco")
