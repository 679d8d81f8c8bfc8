"""refshade's Python package against its command line: the same bits, the same figures,
errors as Python exceptions, the GIL released while rendering.

The command line is ../target/release/refshade (or $REFSHADE_BIN): `cargo build --release`
before `pytest python/tests` (.ci/run does both).
"""

import json
import os
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

import refshade

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "scenes" / "default.toml"
BIN = Path(os.environ.get("REFSHADE_BIN", ROOT / "target" / "release" / "refshade"))


def cli(*args, cwd=None):
    out = subprocess.run([str(BIN), *map(str, args)], cwd=cwd, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out


@pytest.fixture(scope="module")
def scene():
    return refshade.Scene.load(DEFAULT)


def test_render_gives_the_clis_bits(scene, tmp_path):
    cli("render", DEFAULT, "-o", tmp_path / "c.png", "--exr", tmp_path / "c.exr",
        "--json", tmp_path / "c.json", "--threads", "1")
    record = json.loads((tmp_path / "c.json").read_text())
    frame = refshade.render(scene)
    assert frame.image.shape == (480, 640, 3) and frame.image.dtype == np.float32
    assert frame.image_sha256 == record["image_sha256"]
    assert frame.counts == record["counts"]
    frame.save(png=tmp_path / "p.png", exr=tmp_path / "p.exr")
    assert (tmp_path / "p.exr").read_bytes() == (tmp_path / "c.exr").read_bytes()
    assert (tmp_path / "p.png").read_bytes() == (tmp_path / "c.png").read_bytes()


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_raster_gives_the_clis_bits(scene, tmp_path, shading):
    cli("raster", DEFAULT, "--shading", shading, "--json", tmp_path / "r.json")
    record = json.loads((tmp_path / "r.json").read_text())
    frame = refshade.raster(scene, shading=shading)
    assert frame.image_sha256 == record["image_sha256"]
    assert frame.counts == record["counts"]


def test_the_aovs_are_arrays_of_the_stated_types(scene):
    f = refshade.render(scene, width=64, height=48)
    a = f.aov
    for k in ("emissive", "ambient", "diffuse", "specular", "background", "normal"):
        assert a[k].shape == (48, 64, 3) and a[k].dtype == np.float32, k
    for k in ("triangle_id", "object_id"):
        assert a[k].shape == (48, 64) and a[k].dtype == np.uint32, k
    assert a["depth"].dtype == np.float32
    # the terms sum to the image (the CLI's AOV files do too)
    total = sum(a[k] for k in ("emissive", "ambient", "diffuse", "specular", "background"))
    assert np.allclose(total, f.image, rtol=1e-6, atol=1e-7)
    # nothing hit: u32::MAX, infinite depth
    missed = a["object_id"] == np.iinfo(np.uint32).max
    assert missed.any() and np.isinf(a["depth"][missed]).all()
    assert refshade.render(scene, width=64, height=48, aov=False).aov is None


def test_the_frame_is_handed_over_without_a_copy(scene):
    f = refshade.render(scene, width=32, height=24)
    # a view of the buffer the renderer filled: NumPy does not own it
    assert not f.image.flags["OWNDATA"] and f.image.base is not None
    assert f.image.flags["C_CONTIGUOUS"]


def test_threads_do_not_change_the_image(scene):
    one = refshade.render(scene, width=160, height=120, threads=1)
    two = refshade.render(scene, width=160, height=120, threads=2)
    assert one.image_sha256 == two.image_sha256
    assert np.array_equal(one.image, two.image)


def test_a_scene_from_toml_text_is_the_file(scene):
    text = DEFAULT.read_text()
    s = refshade.Scene.from_toml(text, directory=DEFAULT.parent)
    assert refshade.render(s, width=80, height=60).image_sha256 == \
        refshade.render(scene, width=80, height=60).image_sha256


def test_compare_gives_the_clis_figures(scene, tmp_path):
    cli("render", DEFAULT, "--exr", tmp_path / "ref.exr")
    cli("raster", DEFAULT, "--shading", "gouraud", "--exr", tmp_path / "g.exr")
    cli("compare", tmp_path / "g.exr", tmp_path / "ref.exr", "--json", tmp_path / "c.json")
    want = json.loads((tmp_path / "c.json").read_text())["comparison"]
    got = refshade.compare(refshade.raster(scene, shading="gouraud"), refshade.render(scene))
    for k in ("pixel", "ssim", "flip"):
        assert got[k] == want[k], k


def test_compare_takes_8_bit_images():
    a = np.zeros((32, 32, 3), dtype=np.uint8)
    b = a.copy()
    b[8:16, 8:16] = 255
    lin = refshade.compare(b, a)
    srgb = refshade.compare(b, a, encoding="srgb", reference_encoding="srgb")
    assert lin["pixel"]["max_abs"] == 1.0 and srgb["pixel"]["max_abs"] == 1.0
    with pytest.raises(ValueError, match="encoding"):
        refshade.compare(b, a, encoding="gamma")


def test_errors_are_python_exceptions(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[render]\nwidth = 0\n")
    with pytest.raises(refshade.SceneError, match=r"bad.toml:2: render.width"):
        refshade.Scene.load(bad)
    assert issubclass(refshade.SceneError, ValueError)
    with pytest.raises(refshade.SceneError, match=r"<toml>:1:"):
        refshade.Scene.from_toml("[render\n")
    with pytest.raises(FileNotFoundError):
        refshade.Scene.load(tmp_path / "missing.toml")
    s = refshade.Scene.load(DEFAULT)
    with pytest.raises(ValueError, match="shading"):
        refshade.raster(s, shading="toon")
    with pytest.raises(ValueError, match="width"):
        refshade.render(s, width=0)
    with pytest.raises(ValueError, match="H x W x 3"):
        refshade.compare(np.zeros((4, 4)), np.zeros((4, 4)))


def test_the_gil_is_released_while_rendering(scene):
    ticks = []
    done = threading.Event()

    def tick():
        while not done.is_set():
            ticks.append(1)
            done.wait(0.001)

    t = threading.Thread(target=tick)
    t.start()
    try:
        f = refshade.render(scene, width=960, height=720)
    finally:
        done.set()
        t.join()
    # the render takes tens of milliseconds at least; a thread blocked on the GIL the whole
    # time would have ticked at most once or twice
    assert f.timings["render_s"] > 0.01
    assert len(ticks) >= 5, (len(ticks), f.timings)


def test_gltf_and_obj_files_are_scenes(tmp_path):
    (tmp_path / "tet.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    s = refshade.Scene.load(tmp_path / "tet.obj")
    assert s.triangle_count == 4 and "[camera]" in s.generated_toml
    assert refshade.render(s, width=64, height=48).counts["hit_pixels"] > 100
