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
