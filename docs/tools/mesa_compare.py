#!/usr/bin/env python3
"""Side-by-side check of refshade's rasterizer against Mesa's llvmpipe (../shared/peers/gl).

For every scene given and every shading model (flat, gouraud, phong): runs the GL peer
(glpeer.py --pipeline glsl --ids) and `refshade raster --shading M` on the same file, then
reports
  - triangle-id agreement over pixels either covers (target >= 99.5%),
  - the fraction of agreeing pixels whose float RGB differ by <= 1e-4 (target >= 99.9%),
  - the worst difference there, and both tools' frame times (Mesa: median frame, clear +
    draws + glFinish; refshade: timings.render_s of a run without AOVs).
Not a test: the project's tests never need the peers. Run with the peer's venv python:

  PY=$HOME/.cache/refshade-peers/venv-gl/bin/python
  $PY docs/tools/mesa_compare.py ../shared/peers/gl/scenes/*.toml
  $PY docs/tools/mesa_compare.py --convert scenes/geometry/*.toml

With --convert, each scene is one of ours: every object is written to OBJ with
`refshade mesh` (world space, the normals in use), the peer renders a copy of the scene that
points at those files (`normals = "file"`, no transforms), and refshade renders the original,
so the check also covers the mesh export.
"""
import json
import os
import subprocess
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
PEER = os.path.join(ROOT, "..", "shared", "peers", "gl")
sys.path.insert(0, PEER)
import glpeer  # noqa: E402


def exr_channels(path):
    import OpenEXR
    with OpenEXR.File(path) as f:
        return {k: np.asarray(v.pixels) for k, v in f.channels().items()}


def toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def convert(scene, binary, out):
    """Our scene -> a scene of OBJ files written by `refshade mesh`; returns its path."""
    import tomllib
    with open(scene, "rb") as f:
        doc = tomllib.load(f)
    name = os.path.splitext(os.path.basename(scene))[0]
    lines = []
    for table in ("render", "camera", "ambient"):
        if table in doc:
            lines.append(f"[{table}]")
            lines += [f"{k} = {toml_value(v)}" for k, v in doc[table].items()]
    for light in doc.get("light", []):
        lines.append("[[light]]")
        lines += [f"{k} = {toml_value(v)}" for k, v in light.items()]
    for i, obj in enumerate(doc.get("object", [])):
        path = os.path.join(out, f"{name}.obj{i}.obj")
        subprocess.run([binary, "mesh", scene, "--object", str(i), "-o", path], check=True,
                       stderr=subprocess.DEVNULL)
        lines.append("[[object]]")
        lines.append(f"mesh = {toml_value(path)}")
        lines.append('normals = "file"')
        if "material" in obj:
            lines.append("[object.material]")
            lines += [f"{k} = {toml_value(v)}" for k, v in obj["material"].items()]
    conv = os.path.join(out, f"{name}.converted.toml")
    with open(conv, "w") as f:
        f.write("\n".join(lines) + "\n")
    return conv


def main():
    out = os.environ.get("OUT", "/tmp/refshade-mesa")
    args = sys.argv[1:]
    converting = "--convert" in args
    args = [a for a in args if a != "--convert"]
    modes = os.environ.get("MODES", "flat,gouraud,phong").split(",")
    os.makedirs(out, exist_ok=True)
    binary = os.path.join(ROOT, "target", "release", "refshade")
    for scene in args:
        name = os.path.splitext(os.path.basename(scene))[0]
        peer_scene = convert(scene, binary, out) if converting else scene
        for mode in modes:
            prefix = os.path.join(out, f"{name}.{mode}")
            subprocess.run([sys.executable, os.path.join(PEER, "glpeer.py"), peer_scene, "--pipeline", "glsl",
                            "--shading", mode, "--ids", "--frames", "3", "--out", prefix],
                           check=True, stdout=subprocess.DEVNULL)
            subprocess.run([binary, "raster", scene, "--shading", mode, "--exr", prefix + ".rs.exr",
                            "--aov", prefix + ".aov", "--json", prefix + ".rs.json"],
                           check=True, stderr=subprocess.DEVNULL)
            subprocess.run([binary, "raster", scene, "--shading", mode, "--exr", prefix + ".rs-t.exr",
                            "--json", prefix + ".rs-t.json"], check=True, stderr=subprocess.DEVNULL)
            peer = glpeer.read_pfm(prefix + ".pfm").astype(np.float64)
            peer_ids = np.load(prefix + ".ids.npy").astype(np.int64)
            ours = exr_channels(prefix + ".rs.exr")
            rgb = ours["RGB"] if "RGB" in ours else np.stack([ours["R"], ours["G"], ours["B"]], -1)
            rgb = rgb.astype(np.float64).reshape(peer.shape)
            ids = exr_channels(os.path.join(prefix + ".aov", "triangle_id.exr"))["id"].astype(np.int64)
            ids = np.where(ids == 0xFFFFFFFF, -1, ids).reshape(peer_ids.shape)
            either = (ids >= 0) | (peer_ids >= 0)
            agree = either & (ids == peer_ids)
            diff = np.abs(rgb - peer).max(-1)
            close = agree & (diff <= 1e-4)
            pj = json.load(open(prefix + ".json"))
            tj = json.load(open(prefix + ".rs-t.json"))
            frame = pj["timings"].get("frame_median_s", float("nan"))
            ours_s = tj["timings"]["render_s"]
            print(f"{name} {mode}: {either.sum()} covered pixels; ids agree {agree.sum() / either.sum():.4%} "
                  f"({(either & ~agree).sum()} differ); values within 1e-4 on "
                  f"{close.sum() / max(agree.sum(), 1):.4%} of agreeing pixels; max |diff| there "
                  f"{diff[agree].max() if agree.any() else 0:.2e}; mesa frame {frame:.3f} s, "
                  f"refshade render_s {ours_s:.3f} s ({ours_s / frame:.2f}x)", flush=True)


if __name__ == "__main__":
    main()
