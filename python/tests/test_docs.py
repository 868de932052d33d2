"""The Python snippets of docs/python.md run, in order, in one namespace: the tutorial stays
true to the package."""

from __future__ import annotations

import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "python.md"


def test_the_tutorial_runs():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) >= 5, "docs/python.md lost its examples"
    namespace: dict = {}
    for i, block in enumerate(blocks):
        code = compile(block, f"docs/python.md, python block {i + 1}", "exec")
        exec(code, namespace)
    assert namespace["summary"]["end_reason"] in ("all_home", "stalled", "step_limit")
    assert len(namespace["robots"]) == namespace["summary"]["n_robots"]
    assert list(namespace["runs"]["algo"]) == ["naive", "hpr", "hpr-plus"]
