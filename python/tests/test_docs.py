"""docs/python.md's examples run as written (in a scratch folder holding scenes/)."""

import os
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
    # exactly as written: nothing prepended (matplotlib draws off-screen by its environment)
    script.write_text("\n".join(blocks))
    env = dict(os.environ, MPLBACKEND="Agg")
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600, env=env)
    assert out.returncode == 0, out.stdout + out.stderr
    for f in ("ref.png", "ref.exr", "ref-raw.exr", "ref-view.png", "aov/specular.exr", "built.toml",
              "built-meshes/array0.obj", "profile.png", "refs/manifest.json",
              "refs/default/reference.exr", "report/index.html"):
        assert (tmp_path / f).exists(), f


def test_the_module_docstrings_example_runs(tmp_path):
    """`help(refshade)` shows an example: its indented lines run as written."""
    import refshade
    lines = [l[4:] for l in refshade.__doc__.splitlines() if l.startswith("    ")]
    assert any("compare" in l for l in lines)
    shutil.copytree(ROOT / "scenes", tmp_path / "scenes")
    script = tmp_path / "docstring.py"
    script.write_text("\n".join(lines) + "\n")
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    assert float(out.stdout.strip()) > 0.0, out.stdout


def test_the_type_stubs_match_the_implementation():
    """Every function and method of `refshade/__init__.pyi` has the implementation's
    parameters (names, order, defaults); every public function of the package is stubbed."""
    import ast
    import inspect
    import refshade
    stub = ast.parse((ROOT / "python" / "pysrc" / "refshade" / "__init__.pyi").read_text())

    def params(node):
        a = node.args
        names = [x.arg for x in a.posonlyargs + a.args]
        defaults = [None] * (len(names) - len(a.defaults)) + [ast.literal_eval(d) for d in a.defaults]
        out = list(zip(names, defaults))
        out += [(x.arg, ast.literal_eval(d) if d is not None else None)
                for x, d in zip(a.kwonlyargs, a.kw_defaults)]
        return out

    def actual(fn):
        out = []
        for p in inspect.signature(fn).parameters.values():
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            out.append((p.name, None if p.default is p.empty else p.default))
        return out

    def same(want, got):
        # a stub's `= ...` says "has a default" without repeating it
        return len(want) == len(got) and all(
            w[0] == g[0] and (w[1] == g[1] or (w[1] is Ellipsis and g[1] is not None))
            for w, g in zip(want, got))

    stubbed = set()
    checked = 0
    for node in stub.body:
        if isinstance(node, ast.FunctionDef):
            stubbed.add(node.name)
            want, got = params(node), actual(getattr(refshade, node.name))
            assert same(want, got), f"{node.name}: stub {want} != {got}"
            checked += 1
        elif isinstance(node, ast.ClassDef):
            stubbed.add(node.name)
            cls = getattr(refshade, node.name)
            for m in node.body:
                if isinstance(m, ast.FunctionDef) and not m.name.startswith("__"):
                    impl = inspect.getattr_static(cls, m.name)
                    if isinstance(impl, (staticmethod, classmethod)):
                        impl = impl.__func__
                    if isinstance(impl, property) or not callable(impl):
                        continue
                    got = actual(impl)
                    want = params(m)
                    if isinstance(inspect.getattr_static(cls, m.name), classmethod):
                        want = want[1:]
                        got = got[1:] if got and got[0][0] == "cls" else got
                    assert same(want, got), f"{node.name}.{m.name}: stub {want} != {got}"
                    checked += 1
    assert checked >= 10, checked
    public = {n for n, v in vars(refshade).items()
              if not n.startswith("_") and inspect.isfunction(v) and v.__module__ == "refshade"}
    assert public <= stubbed, public - stubbed
