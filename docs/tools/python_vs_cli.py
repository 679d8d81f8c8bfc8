"""The cost of calling refshade from Python against the command line, side by side.

Alternates `refshade render` (one process per frame, its --json `timings.render_s`) with
`refshade.render(scene)` in one Python process (its `timings.render_s`, and the call's wall
time beyond build and render: the hand-over of the arrays), ROUNDS times, at SIZE; prints
the medians and their ratio. Both without AOVs (the CLI computes them only with --aov).

    python docs/tools/python_vs_cli.py [--rounds 7] [--size 1920x1080] [--scene scenes/default.toml]
"""

import argparse
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import refshade

ROOT = Path(__file__).resolve().parents[2]

ap = argparse.ArgumentParser()
ap.add_argument("--rounds", type=int, default=7)
ap.add_argument("--size", default="1920x1080")
ap.add_argument("--scene", default=str(ROOT / "scenes" / "default.toml"))
ap.add_argument("--bin", default=str(ROOT / "target" / "release" / "refshade"))
a = ap.parse_args()
w, h = map(int, a.size.split("x"))
scene = refshade.Scene.load(a.scene)
cli, py, extra = [], [], []
with tempfile.TemporaryDirectory() as d:
    for _ in range(a.rounds):
        j = Path(d) / "r.json"
        subprocess.run([a.bin, "render", a.scene, "--width", str(w), "--height", str(h),
                        "--json", str(j)], check=True, capture_output=True)
        cli.append(json.loads(j.read_text())["timings"]["render_s"])
        t = time.perf_counter()
        f = refshade.render(scene, width=w, height=h, aov=False)
        wall = time.perf_counter() - t
        py.append(f.timings["render_s"])
        extra.append(wall - f.timings["render_s"] - f.timings["build_s"])
m_cli, m_py = statistics.median(cli), statistics.median(py)
print(f"{a.size}, {a.rounds} alternating rounds")
print(f"CLI    render_s median {m_cli:.4f} s  (all: {', '.join(f'{x:.4f}' for x in cli)})")
print(f"Python render_s median {m_py:.4f} s  (all: {', '.join(f'{x:.4f}' for x in py)})")
print(f"ratio Python / CLI {m_py / m_cli:.3f}")
print(f"Python call beyond build + render (hand-over): median {statistics.median(extra) * 1e3:.2f} ms")
