"""Every ```python block of docs/python.md and docs/scaling.md runs, from the
repository's root, in a fresh interpreter (so that each block stands on its own,
as a reader would copy it). A block of scaling.md that imports an engine which is
not installed here (Ray) is skipped, and says so."""
import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
PAGES = ["docs/python.md", "docs/scaling.md"]
BLOCKS = [
    (page, b)
    for page in PAGES
    for b in re.findall(r"```python\n(.*?)```", (ROOT / page).read_text(), re.S)
]


def test_the_pages_have_examples():
    assert sum(p == "docs/python.md" for p, _ in BLOCKS) >= 5
    assert sum(p == "docs/scaling.md" for p, _ in BLOCKS) >= 2


@pytest.mark.parametrize("i", range(len(BLOCKS)))
def test_example_runs(i):
    page, block = BLOCKS[i]
    for engine in ["ray"]:
        if re.search(rf"^import {engine}\b", block, re.M) and importlib.util.find_spec(engine) is None:
            pytest.skip(f"{page}: the block needs {engine}, which is not installed")
    p = subprocess.run([sys.executable, "-c", block], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, f"{page}, block {i}:\n{block}\n{p.stderr}"
