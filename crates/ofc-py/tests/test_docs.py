"""Every ```python block of docs/python.md runs, from the repository's root, in
a fresh interpreter (so that each block stands on its own, as a reader would
copy it)."""
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
BLOCKS = re.findall(r"```python\n(.*?)```", (ROOT / "docs/python.md").read_text(), re.S)


def test_the_page_has_examples():
    assert len(BLOCKS) >= 5


@pytest.mark.parametrize("i", range(len(BLOCKS)))
def test_example_runs(i):
    p = subprocess.run([sys.executable, "-c", BLOCKS[i]], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, f"block {i}:\n{BLOCKS[i]}\n{p.stderr}"
