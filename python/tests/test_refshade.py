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


def same_file(a, b):
    """Whether two files hold the same bytes. Compared here rather than in the assert: pytest
    explains a failed `==` of two byte strings with a diff, which for a megabyte-sized image
    ran for tens of minutes instead of failing."""
    return Path(a).read_bytes() == Path(b).read_bytes()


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
    assert same_file(tmp_path / "p.exr", tmp_path / "c.exr")
    assert same_file(tmp_path / "p.png", tmp_path / "c.png")


def test_save_takes_the_clis_exr_compression(scene, tmp_path):
    cli("render", DEFAULT, "--exr", tmp_path / "c.exr", "--aov", tmp_path / "c_aov",
        "--exr-compression", "none")
    frame = refshade.render(scene)
    frame.save(exr=tmp_path / "p.exr", aov_dir=tmp_path / "p_aov", compression="none")
    assert same_file(tmp_path / "p.exr", tmp_path / "c.exr")
    for f in sorted((tmp_path / "c_aov").iterdir()):
        assert same_file(tmp_path / "p_aov" / f.name, f), f.name
    with pytest.raises(ValueError, match="compression"):
        frame.save(exr=tmp_path / "bad.exr", compression="piz")
    assert not (tmp_path / "bad.exr").exists()


def test_save_takes_the_clis_png_encoding(scene, tmp_path):
    cli("render", DEFAULT, "-o", tmp_path / "c.png", "--png-encoding", "srgb")
    frame = refshade.render(scene)
    frame.save(png=tmp_path / "p.png", png_encoding="srgb")
    assert same_file(tmp_path / "p.png", tmp_path / "c.png")
    frame.save(png=tmp_path / "lin.png")
    assert not same_file(tmp_path / "lin.png", tmp_path / "c.png")
    with pytest.raises(ValueError, match="png_encoding"):
        frame.save(png=tmp_path / "bad.png", png_encoding="gamma22")
    assert not (tmp_path / "bad.png").exists()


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


LIT = {
    "render": {"width": 96, "height": 72},
    "camera": {"eye": [0.5, 1.0, 3.0], "target": [0.3, 0.3, 0.3]},
    "light": [{"kind": "point", "position": [2.0, 3.0, 4.0], "intensity": [1.0, 1.0, 1.0]}],
}
TET_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
TET_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


def test_a_dict_is_the_same_scene_as_its_toml():
    d = dict(LIT, object=[{"shape": "torus", "material": {"ks": [0.4, 0.4, 0.4], "n": 20.0}}])
    text = """
[render]
width = 96
height = 72
[camera]
eye = [0.5, 1.0, 3.0]
target = [0.3, 0.3, 0.3]
[[light]]
kind = "point"
position = [2.0, 3.0, 4.0]
intensity = [1.0, 1.0, 1.0]
[[object]]
shape = "torus"
[object.material]
ks = [0.4, 0.4, 0.4]
n = 20.0
"""
    a = refshade.render(refshade.Scene.from_dict(d))
    b = refshade.render(refshade.Scene.from_toml(text))
    assert a.image_sha256 == b.image_sha256


@pytest.mark.parametrize("normals", ["faceted", "smooth", "file"])
def test_a_mesh_from_arrays_is_the_same_mesh_as_from_an_obj(tmp_path, normals):
    obj = TET_OBJ
    o = {"vertices": TET_V, "faces": TET_F, "normals": normals}
    if normals == "file":
        # vertex normals given as an array, and as vn lines
        vn = TET_V - 0.25
        vn /= np.linalg.norm(vn, axis=1, keepdims=True)
        o["normals"] = vn
        obj = "".join(f"v {a} {b} {c}\n" for a, b, c in TET_V)
        obj += "".join(f"vn {float(a)!r} {float(b)!r} {float(c)!r}\n" for a, b, c in vn)
        obj += "".join(f"f {a}//{a} {b}//{b} {c}//{c}\n" for a, b, c in TET_F + 1)
    (tmp_path / "tet.obj").write_text(obj)
    arrays = refshade.Scene.from_dict(dict(LIT, object=[o]))
    from_obj = dict(LIT, object=[{"mesh": "tet.obj", "normals": "file" if normals == "file" else normals}])
    file_scene = refshade.Scene.from_dict(from_obj, directory=tmp_path)
    assert refshade.render(arrays).image_sha256 == refshade.render(file_scene).image_sha256


def test_a_python_built_scene_renders_from_the_cli(tmp_path):
    s = refshade.Scene.from_dict(dict(LIT, object=[{"vertices": TET_V, "faces": TET_F, "normals": "smooth"}]))
    with pytest.raises(ValueError, match="give a path"):
        s.to_toml()
    s.to_toml(tmp_path / "built.toml")
    assert (tmp_path / "built-meshes" / "array0.obj").exists()
    cli("render", tmp_path / "built.toml", "--json", tmp_path / "b.json", "-o", tmp_path / "b.png")
    record = json.loads((tmp_path / "b.json").read_text())
    assert record["image_sha256"] == refshade.render(s).image_sha256
    # a scene from text is its own text
    t = refshade.Scene.from_toml(DEFAULT.read_text(), directory=DEFAULT.parent)
    assert t.to_toml() == DEFAULT.read_text()


def test_bad_dicts_and_arrays_name_the_field():
    with pytest.raises(refshade.SceneError, match=r"^<dict>: render.width: 0 is outside"):
        refshade.Scene.from_dict({"render": {"width": 0}})
    with pytest.raises(refshade.SceneError, match=r"object\[0\]: face 1 has vertex 9"):
        refshade.Scene.from_dict({"object": [{"vertices": TET_V, "faces": [[0, 1, 2], [0, 1, 9]]}]})
    with pytest.raises(refshade.SceneError, match=r"object\[0\].faces: integers"):
        refshade.Scene.from_dict({"object": [{"vertices": TET_V, "faces": TET_F * 1.0}]})
    bad = TET_V.copy()
    bad[2, 1] = np.nan
    with pytest.raises(refshade.SceneError, match="vertices row 2 is not finite"):
        refshade.Scene.from_dict({"object": [{"vertices": bad, "faces": TET_F, "normals": "faceted"}]})
    with pytest.raises(refshade.SceneError, match="no vertex normals"):
        refshade.Scene.from_dict({"object": [{"vertices": TET_V, "faces": TET_F}]})


def test_ctrl_c_interrupts_a_long_render_within_a_second(tmp_path):
    # a child process renders a frame of several seconds and sends itself SIGINT after 0.5 s
    # (its handler set, not inherited: a parent that ignores SIGINT, as a shell's background
    # job without job control does, leaves Python's SIGINT ignored, and nothing would come)
    script = f"""
import os, signal, threading, time, refshade
signal.signal(signal.SIGINT, signal.default_int_handler)
s = refshade.Scene.load({str(DEFAULT)!r})
sent = []
def interrupt():
    time.sleep(0.5)
    sent.append(time.perf_counter())
    os.kill(os.getpid(), signal.SIGINT)
threading.Thread(target=interrupt, daemon=True).start()
try:
    refshade.render(s, width=4096, height=4096, spp=4)
    print("finished")
except KeyboardInterrupt:
    print("interrupted", time.perf_counter() - sent[0])
"""
    out = subprocess.run([os.sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    words = out.stdout.split()
    assert words and words[0] == "interrupted", out.stdout + out.stderr
    assert float(words[1]) < 1.0, words


def test_the_summary_is_the_clis_record(scene, tmp_path):
    cli("render", DEFAULT, "--json", tmp_path / "c.json", "-o", tmp_path / "c.png")
    want = json.loads((tmp_path / "c.json").read_text())
    got = refshade.render(scene).summary
    assert set(got) == set(want)
    for k in ("renderer", "render", "camera", "precision", "image_size", "objects", "lights",
              "light_samples", "plan", "counts", "image_sha256", "warnings"):
        assert got[k] == want[k], k
    assert got["scene"]["sha256"] == want["scene"]["sha256"]


def test_compare_with_aovs_gives_the_clis_mach_and_highlight_figures(scene, tmp_path):
    ref = refshade.render(scene)
    g = refshade.raster(scene, shading="gouraud")
    ref.save(exr=tmp_path / "ref.exr", aov_dir=tmp_path / "ref_aov")
    g.save(exr=tmp_path / "g.exr", aov_dir=tmp_path / "g_aov")
    # the AOV files are the CLI's, byte for byte
    cli("render", DEFAULT, "--aov", tmp_path / "cli_aov")
    for f in sorted((tmp_path / "cli_aov").iterdir()):
        assert same_file(tmp_path / "ref_aov" / f.name, f), f.name
    cli("compare", tmp_path / "g.exr", tmp_path / "ref.exr", "--test-aov", tmp_path / "g_aov",
        "--ref-aov", tmp_path / "ref_aov", "--json", tmp_path / "c.json",
        "--heatmap", tmp_path / "h.png")
    want = json.loads((tmp_path / "c.json").read_text())["comparison"]
    got = refshade.compare(g, ref)
    assert got["mach"] is not None and got["specular"] is not None
    assert got == want
    picture = refshade.heatmap(g, ref)
    png = (tmp_path / "h.png").read_bytes()
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert picture.shape == (height, width, 3) and picture.dtype == np.uint8
    assert picture.max() > picture.min()


def test_images_in_float64_on_request(scene):
    f = refshade.render(scene, width=32, height=24, dtype=np.float64)
    assert f.image.dtype == np.float64
    g = refshade.render(scene, width=32, height=24)
    assert np.array_equal(f.image, g.image.astype(np.float64))
    with pytest.raises(ValueError, match="dtype"):
        refshade.render(scene, width=8, height=8, dtype=np.int32)


def test_gpu_gives_the_clis_bits(scene, tmp_path):
    try:
        f = refshade.gpu(scene, shading="phong", width=160, height=120)
    except RuntimeError as e:
        if os.environ.get("CI"):
            raise
        pytest.skip(f"no GPU adapter: {e}")
    cli("gpu", DEFAULT, "--shading", "phong", "--width", 160, "--height", 120,
        "--json", tmp_path / "g.json")
    record = json.loads((tmp_path / "g.json").read_text())
    assert f.image_sha256 == record["image_sha256"]
    assert f.adapter["name"] == record["adapter"]["name"]


def png_bytes(a):
    """A PNG of the uint8 or uint16 array `a` (H x W x 3 or 4), written here with zlib, so
    that the test's file is not refshade's nor the image crate's."""
    import struct
    import zlib
    h, w, c = a.shape
    depth = 16 if a.dtype == np.uint16 else 8
    rows = a.astype(">u2" if depth == 16 else "u1").reshape(h, -1).tobytes()
    stride = w * c * depth // 8
    raw = b"".join(b"\0" + rows[y * stride:(y + 1) * stride] for y in range(h))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    ihdr = struct.pack(">IIBBBBB", w, h, depth, 6 if c == 4 else 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


@pytest.fixture(scope="module")
def reference_frame(scene):
    return refshade.render(scene, width=64, height=48)


def test_arrays_are_read_as_the_command_line_reads_files(tmp_path, reference_frame):
    """A uint16 RGBA array (what imageio gives for a 16-bit PNG with alpha) and a uint8 one:
    `compare` on the array gives the figures `refshade compare --json` gives on the PNG of
    the same samples, with the same alpha compositing, background and encoding; and
    `read_image` reads that PNG to the same bits as the array."""
    ref = reference_frame
    ref.save(exr=tmp_path / "ref.exr")
    rng = np.random.default_rng(7)
    lin = np.clip(ref.image, 0, 1)
    for dtype, top in ((np.uint16, 65535), (np.uint8, 255)):
        rgba = np.empty(lin.shape[:2] + (4,), dtype)
        rgba[..., :3] = np.round(lin * top)
        rgba[..., 3] = rng.integers(top // 2, top + 1, lin.shape[:2])
        png = tmp_path / f"t{top}.png"
        png.write_bytes(png_bytes(rgba))
        for encoding in ("linear", "srgb"):
            args = ["compare", png, tmp_path / "ref.exr", "--test-encoding", encoding,
                    "--background", "0.2,0.4,0.6", "--json", tmp_path / "c.json"]
            cli(*args)
            want = json.loads((tmp_path / "c.json").read_text())["comparison"]
            got = refshade.compare(rgba, ref.image, encoding=encoding, background=(0.2, 0.4, 0.6))
            assert got["pixel"] == want["pixel"], (dtype, encoding)
            assert got["flip"] == want["flip"], (dtype, encoding)
            a = refshade.read_image(png, encoding=encoding, background=(0.2, 0.4, 0.6))
            assert a.dtype == np.float32 and a.shape == lin.shape
            b = refshade._image(rgba, encoding, "over", (0.2, 0.4, 0.6), False)
            assert np.array_equal(a, b), (dtype, encoding)
        # alpha ignored: the colour as stored
        ignored = refshade.read_image(png, alpha="ignore")
        assert np.array_equal(ignored, (rgba[..., :3].astype(np.float32) / top))


def test_compare_flips_and_fails_as_the_command_line_does(tmp_path, reference_frame):
    ref = reference_frame
    test = refshade.raster(refshade.Scene.load(DEFAULT), width=64, height=48, shading="gouraud")
    plain = refshade.compare(test, ref)
    flipped = refshade.compare(np.ascontiguousarray(test.image[::-1]), ref.image, flip_y=True)
    assert flipped["pixel"] == refshade.compare(test.image, ref.image)["pixel"]
    assert "failed" not in plain
    loose = refshade.compare(test, ref, fail_above={"flip": 1.0})
    assert loose["failed"] == []
    tight = refshade.compare(test, ref, fail_above=["flip=0", "rmse=1"])
    assert len(tight["failed"]) == 1 and "flip" in tight["failed"][0], tight["failed"]
    with pytest.raises(ValueError, match="no_such_metric"):
        refshade.compare(test, ref, fail_above={"no_such_metric": 1.0})
    with pytest.raises(ValueError, match="alpha"):
        refshade.compare(test.image, ref.image, alpha="sometimes")


def _small_suite(d):
    """Two small scenes in a folder: what a suite of references is made from."""
    scenes = d / "suite"
    scenes.mkdir()
    base = ('[render]\nwidth = 48\nheight = 36\n\n[[light]]\nkind = "point"\n'
            'position = [2.0, 2.0, 3.0]\nintensity = [1.0, 1.0, 1.0]\n\n[[object]]\n')
    (scenes / "ball.toml").write_text(base + 'shape = "icosphere"\nsubdivisions = 2\n')
    (scenes / "box.toml").write_text(base + 'shape = "cube"\n')
    return scenes


def _without_times(x):
    """A record without its timings (which differ between two runs of the same work)."""
    if isinstance(x, dict):
        return {k: _without_times(v) for k, v in x.items() if k not in ("seconds", "created")}
    if isinstance(x, list):
        return [_without_times(v) for v in x]
    return x


def test_references_and_verify_are_the_commands(tmp_path):
    scenes = _small_suite(tmp_path)
    m = refshade.references(scenes, tmp_path / "refs")
    assert m["complete"] and sorted(m["scenes"]) == ["ball", "box"]
    assert m == json.loads((tmp_path / "refs" / "manifest.json").read_text())
    # the command's folder holds the same references, bit for bit
    cli("references", scenes, "-o", tmp_path / "cli-refs")
    for name in ["ball", "box"]:
        assert same_file(tmp_path / "refs" / name / "reference.exr",
                         tmp_path / "cli-refs" / name / "reference.exr")
    # a second run keeps what is up to date (same entries)
    again = refshade.references([scenes / "ball.toml", scenes / "box.toml"], tmp_path / "refs")
    assert again["scenes"] == m["scenes"]
    # renders: one the reference itself, one off by a little in one pixel
    renders = tmp_path / "renders"
    renders.mkdir()
    ball = refshade.read_image(tmp_path / "refs" / "ball" / "reference.exr")
    box = refshade.read_image(tmp_path / "refs" / "box" / "reference.exr")
    box[10, 20] += 0.01
    refshade.Frame(ball, None, {}).save(exr=renders / "ball.exr")
    refshade.Frame(box, None, {}).save(exr=renders / "box.exr")
    v = refshade.verify(renders, tmp_path / "refs", output=tmp_path / "report")
    status = {s["name"]: s["status"] for s in v["scenes"]}
    assert status == {"ball": "pass", "box": "fail"}, status
    assert v["summary"]["pass"] == 1 and v["summary"]["fail"] == 1
    assert (tmp_path / "report" / "index.html").is_file()
    assert v == json.loads((tmp_path / "report" / "verify.json").read_text())
    # the command's verify.json says the same (but for the time each scene took)
    out = subprocess.run([str(BIN), "verify", renders, tmp_path / "refs", "-o", tmp_path / "cli"],
                         capture_output=True, text=True)
    assert out.returncode == 1, out.stderr
    cli_v = json.loads((tmp_path / "cli" / "verify.json").read_text())
    assert _without_times(v) == _without_times(cli_v)
    # thresholds as the command's
    loose = refshade.verify(renders, tmp_path / "refs", fail_above={"max_abs": 0.02})
    assert loose["summary"]["fail"] == 0


def test_references_errors_are_golden_errors(tmp_path):
    with pytest.raises(refshade.GoldenError, match="no-such"):
        refshade.references([tmp_path / "no-such.toml"], tmp_path / "refs")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "broken.toml").write_text("[render]\nwidth = -3\n")
    with pytest.raises(refshade.GoldenError, match="broken") as e:
        refshade.references(bad, tmp_path / "refs")
    assert "run again" in str(e.value)
    assert not json.loads((tmp_path / "refs" / "manifest.json").read_text())["complete"]
    with pytest.raises(refshade.GoldenError, match="nothing-here"):
        refshade.verify(tmp_path, tmp_path / "nothing-here")


def test_installed_from_the_abi3_wheel_without_rust():
    """.ci/run builds one abi3 wheel and installs it into a fresh venv with no cargo or rustc
    on PATH (REFSHADE_WHEEL names it): the package under test is that wheel's."""
    import importlib.metadata
    import shutil
    wheel = os.environ.get("REFSHADE_WHEEL")
    if wheel is None:
        if os.environ.get("CI") == "true":
            pytest.fail("under CI the suite runs against the wheel (.ci/run sets REFSHADE_WHEEL)")
        pytest.skip("not installed from a wheel by .ci/run")
    assert shutil.which("cargo") is None and shutil.which("rustc") is None
    assert "-cp39-abi3-" in Path(wheel).name, wheel
    meta = importlib.metadata.distribution("refshade").read_text("WHEEL")
    assert "Root-Is-Purelib: false" in meta
    assert any(line.startswith("Tag: cp39-abi3-") for line in meta.splitlines()), meta
    assert "site-packages" in refshade.__file__, refshade.__file__
