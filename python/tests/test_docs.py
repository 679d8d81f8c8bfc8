"""docs/python.md's examples run as written (in a scratch folder holding scenes/)."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_the_tutorials_examples_run(tmp_path):
    text = (ROOT / "docs" / "python.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) >= 4
    shutil.copytree(ROOT / "scenes", tmp_path / "scenes")
    script = tmp_path / "tutorial.py"
    # the blocks run in order, as a reader following the page would run them
    script.write_text("import matplotlib\nmatplotlib.use('Agg')\nimport numpy as np\n" + "\n".join(blocks))
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    for f in ("ref.png", "ref.exr", "ref-raw.exr", "aov/specular.exr", "built.toml",
              "built-meshes/array0.obj", "profile.png"):
        assert (tmp_path / f).exists(), f
