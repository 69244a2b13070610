"""The README's Python example runs as written (the block after the tour "**Python.**")."""

import pathlib
import re

import pytest

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"


def test_readme_python_example_runs():
    pytest.importorskip("magpylib")
    text = README.read_text()
    section = text.split("**Python.**", 1)[1]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert blocks, "the README's Python tour has no ```python block"
    namespace = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    assert namespace["B"].shape == (1, 3) and namespace["J"].shape == (1, 3, 3)
