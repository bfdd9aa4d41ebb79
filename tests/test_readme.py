"""The README's library example runs and estimates the fault."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_library_example_runs():
    text = README.read_text()
    code = re.search(r"## Library\n\n```python\n(.*?)```", text, re.S).group(1)
    namespace: dict = {}
    exec(compile(code.replace("print(", "_ = ("), "README", "exec"), namespace)  # our own text
    result = namespace["result"]
    assert result.status == "ok"
    np.testing.assert_allclose(result.muhat[-1], result.mu[-1], atol=0.1)


def test_readme_opens_with_the_two_commands():
    head = README.read_text().splitlines()[:25]
    joined = "\n".join(head)
    assert "pip install . && tsfault reproduce" in joined
    assert "pip install '.[test]' && python -m pytest" in joined
