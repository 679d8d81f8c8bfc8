#!/usr/bin/env python3
"""Side-by-side check of refshade's reference against the Embree peer (../shared/peers/embree).

For every scene given: runs the peer (rtpeer.py, 2 threads) and `refshade render` on the same
file, then reports
  - triangle-id agreement over pixels where either hits (target >= 99.9%),
  - the fraction of agreeing pixels whose float RGB differ by <= 1e-4 (target >= 99.9%),
  - the worst difference, and both tools' timings: Embree's `ray_cast_s` (closest hit alone)
    beside refshade's `render_s` (rays *and* f64 shading into the beauty image) from a second
    run without AOVs, and `render_s` with AOVs (the per-term, id, depth and normal buffers)
    from the checked run.
Not a test: the project's tests never need the peers. Run with the peer's venv python:

  PY=$HOME/.cache/refshade-peers/venv-embree/bin/python
  $PY docs/tools/peer_compare.py ../shared/peers/embree/scenes/*.toml
"""
import json
import os
import subprocess
import sys

import numpy as np
import OpenEXR

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
PEER = os.path.join(ROOT, "..", "shared", "peers", "embree")
sys.path.insert(0, PEER)
import rtpeer  # noqa: E402


def exr_channels(path):
    with OpenEXR.File(path) as f:
        return {k: np.asarray(v.pixels) for k, v in f.channels().items()}


def main():
    out = os.environ.get("OUT", "/tmp/refshade-peer")
    os.makedirs(out, exist_ok=True)
    binary = os.path.join(ROOT, "target", "release", "refshade")
    for scene in sys.argv[1:]:
        name = os.path.splitext(os.path.basename(scene))[0]
        prefix = os.path.join(out, name)
        subprocess.run([sys.executable, os.path.join(PEER, "rtpeer.py"), scene, "--threads", "2", "--out", prefix],
                       check=True, stdout=subprocess.DEVNULL)
        subprocess.run([binary, "render", scene, "--exr", prefix + ".rs.exr", "--aov", prefix + ".aov",
                        "--json", prefix + ".rs.json"], check=True, stderr=subprocess.DEVNULL)
        # a timing run producing what the peer's timed part produces (an image), no AOVs
        subprocess.run([binary, "render", scene, "--exr", prefix + ".rs-t.exr",
                        "--json", prefix + ".rs-t.json"], check=True, stderr=subprocess.DEVNULL)
        peer_rgb = rtpeer.read_pfm(prefix + ".pfm").astype(np.float64)
        peer_ids = np.load(prefix + ".ids.npy").astype(np.int64)
        ours = exr_channels(prefix + ".rs.exr")
        rgb = ours["RGB"] if "RGB" in ours else np.stack([ours["R"], ours["G"], ours["B"]], -1)
        rgb = rgb.astype(np.float64).reshape(peer_rgb.shape)
        ids = exr_channels(os.path.join(prefix + ".aov", "triangle_id.exr"))["id"].astype(np.int64)
        ids = np.where(ids == 0xFFFFFFFF, -1, ids).reshape(peer_ids.shape)
        either = (ids >= 0) | (peer_ids >= 0)
        agree = either & (ids == peer_ids)
        diff = np.abs(rgb - peer_rgb).max(-1)
        close = agree & (diff <= 1e-4)
        pj = json.load(open(prefix + ".json"))
        rj = json.load(open(prefix + ".rs.json"))
        tj = json.load(open(prefix + ".rs-t.json"))
        ray_cast = pj['timings_s'].get('ray_cast_s', float('nan'))
        print(f"{name}: {either.sum()} hit pixels; ids agree {agree.sum() / either.sum():.6%} "
              f"({(either & ~agree).sum()} differ); values within 1e-4 on {close.sum() / max(agree.sum(), 1):.6%} "
              f"of agreeing pixels; max |diff| there {diff[agree].max() if agree.any() else 0:.2e}; "
              f"embree ray_cast_s {ray_cast:.3f}, refshade render_s {tj['timings']['render_s']:.3f} "
              f"({tj['timings']['render_s'] / ray_cast:.2f}x; with AOVs {rj['timings']['render_s']:.3f})")


if __name__ == "__main__":
    main()
