"""Every script in examples/ runs; the README's Python example is examples/lqr_quickstart.py."""

import re
import runpy
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


def test_readme_example_is_the_quickstart_script():
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"```python\n(.*?)```", readme, re.S).group(1)
    assert block.strip() == (ROOT / "examples" / "lqr_quickstart.py").read_text().strip()
    assert len(block.strip().splitlines()) <= 10


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(script, capsys):
    runpy.run_path(str(script), run_name="__main__")
    assert capsys.readouterr().out


def test_quickstart_learned_p_matches_dare(capsys):
    ns = runpy.run_path(str(ROOT / "examples" / "lqr_quickstart.py"), run_name="__main__")
    np.testing.assert_allclose(ns["result"].P, ns["exact"].P, rtol=1e-8)


def test_guide_python_blocks_run():
    guide = (ROOT / "docs" / "guide.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", guide, re.S)
    assert blocks
    for block in blocks:
        exec(compile(block, "docs/guide.md", "exec"), {})
