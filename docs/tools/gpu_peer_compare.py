#!/usr/bin/env python3
"""`refshade gpu` side by side with Mesa's llvmpipe (../shared/peers/gl, glsl pipeline).

For each scene and shading model, ROUNDS alternating runs of
  - the GL peer: glpeer.py --pipeline glsl --size WxH --frames N (median warm frame:
    clear + draws + glFinish, read-back excluded), and
  - `refshade gpu --frames N` at the same size (timings.frame_median_s: the draws of a frame
    after a warm-up, on the adapter's clock; and the whole command's wall time),
then prints per round the two medians and their ratio, and the median ratio.

Not a test: the project's tests never need the peers. Run with the peer's venv python:

  PY=$HOME/.cache/refshade-peers/venv-gl/bin/python
  $PY docs/tools/gpu_peer_compare.py ../shared/peers/gl/scenes/bunny-dir-spot.toml \
      ../shared/peers/gl/scenes/icosphere-1m.toml

Environment: SIZE (1920x1080), FRAMES (10), ROUNDS (3), MODES (gouraud,phong), OUT.
"""
import json
import os
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
PEER = os.path.join(ROOT, "..", "shared", "peers", "gl")


def main():
    out = os.environ.get("OUT", "/tmp/refshade-gpu-peer")
    size = os.environ.get("SIZE", "1920x1080")
    frames = os.environ.get("FRAMES", "10")
    rounds = int(os.environ.get("ROUNDS", "3"))
    modes = os.environ.get("MODES", "gouraud,phong").split(",")
    w, h = size.split("x")
    os.makedirs(out, exist_ok=True)
    binary = os.path.join(ROOT, "target", "release", "refshade")
    for scene in sys.argv[1:]:
        name = os.path.splitext(os.path.basename(scene))[0]
        for mode in modes:
            ratios = []
            for r in range(rounds):
                prefix = os.path.join(out, f"{name}.{mode}.{r}")
                subprocess.run([sys.executable, os.path.join(PEER, "glpeer.py"), scene, "--pipeline", "glsl",
                                "--shading", mode, "--size", size, "--frames", frames, "--out", prefix],
                               check=True, stdout=subprocess.DEVNULL)
                t = time.perf_counter()
                subprocess.run([binary, "gpu", scene, "--shading", mode, "--width", w, "--height", h,
                                "--frames", frames, "--exr", prefix + ".gpu.exr", "--json", prefix + ".gpu.json"],
                               check=True, stderr=subprocess.DEVNULL)
                wall = time.perf_counter() - t
                mesa = json.load(open(prefix + ".json"))["timings"]
                ours = json.load(open(prefix + ".gpu.json"))["timings"]
                ratio = ours["frame_median_s"] / mesa["frame_median_s"]
                ratios.append(ratio)
                print(f"{name} {mode} round {r}: mesa frame {mesa['frame_median_s'] * 1e3:.1f} ms "
                      f"(setup {mesa['setup_s']:.2f} s), refshade gpu frame {ours['frame_median_s'] * 1e3:.1f} ms "
                      f"({ratio:.2f}x; clock {ours['clock']}), whole command {wall:.2f} s "
                      f"(load {ours['load_s']:.2f}, device {ours['device_s']:.2f}, build {ours['build_s']:.2f}, "
                      f"upload {ours['upload_s']:.2f}, compile {ours['compile_s']:.2f}, draw {ours['draw_s']:.3f}, "
                      f"read-back {ours['readback_s']:.3f}, write {ours['write_s']:.2f})", flush=True)
            print(f"{name} {mode}: median ratio {statistics.median(ratios):.2f}x over {rounds} rounds", flush=True)


if __name__ == "__main__":
    main()
