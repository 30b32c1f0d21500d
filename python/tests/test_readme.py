"""The README's Python example runs as written (from a folder holding the sample data)."""

from __future__ import annotations

import os
import re

from conftest import REPO


def test_the_readme_example_runs(tmp_path, monkeypatch):
    text = (REPO / "README.md").read_text()
    section = text[text.index("## Python package") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    (tmp_path / "testdata").symlink_to(REPO / "testdata")
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    result = scope["result"]
    assert repr(result) == "FusionResult(fused=3600 rows, weights=6 gyros, windows=648 rows, faults=1 rows)"
    assert result.fused.column_names == ["timestamp", "rate", "variance", "mode", "gyros_usable"]
    assert (tmp_path / "out" / "array6_1h" / "manifest.json").exists()
    assert os.path.exists(tmp_path / "out" / "array6_1h" / "array6_1h.mcap")
