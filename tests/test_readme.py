"""The README's quickstart runs as written."""

import re
from pathlib import Path


def test_quickstart_runs():
    text = (Path(__file__).parent.parent / "README.md").read_text()
    code = re.search(r"## Quickstart\n\n```python\n(.*?)```", text, re.S).group(1)
    scope = {}
    exec(compile(code, "README quickstart", "exec"), scope)
    assert scope["u"].shape == (100, 1) and scope["K"].shape == (100, 1, 2)
    assert scope["regions"].n_regions > 1
