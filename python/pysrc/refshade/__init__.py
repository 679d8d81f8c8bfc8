"""refshade in Python: reference images of the classic local illumination models, the
rasterizer's flat, Gouraud and Phong shading, and every measure of the one against the
other, as NumPy arrays in the same process.

    import refshade
    scene = refshade.Scene.load("scenes/default.toml")
    ref = refshade.render(scene)                  # the ray-cast reference (f64 shading)
    test = refshade.raster(scene, shading="gouraud")
    print(refshade.compare(test, ref)["flip"]["pooled"]["mean"])

Images are H x W x 3 float32 arrays of linear values I (row 0 at the top), the bits the
command line writes to its EXR. Rendering and measuring release the GIL.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Optional, Sequence, Union

import numpy as np

from . import _refshade
from ._refshade import GoldenError, Scene, SceneError, __version__


def _json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"{type(x).__name__} is not a scene value")


def _from_dict(d: dict, directory: Union[str, Path] = ".") -> Scene:
    """A scene from the scene format's tables as Python dicts and lists (validated exactly
    like a file; errors name the field's path). An `object` may give `vertices` (N x 3),
    `faces` (M x 3 integers) and optionally `normals` (N x 3) arrays instead of `mesh` or
    `shape`, with the same normal options as a mesh file (`normals = "smooth"` etc.: a
    string is the option, an array the vertex normals, which `"file"`, the default, uses)."""
    d = dict(d)
    meshes = []
    objects = d.get("object")
    if isinstance(objects, list):
        out = []
        for k, o in enumerate(objects):
            if isinstance(o, dict) and ("vertices" in o or "faces" in o):
                o = dict(o)
                if "vertices" not in o or "faces" not in o:
                    raise SceneError(f"<dict>: object[{k}]: vertices and faces go together")
                v = np.ascontiguousarray(o.pop("vertices"), dtype=np.float64)
                f = np.asarray(o.pop("faces"))
                if not np.issubdtype(f.dtype, np.integer):
                    raise SceneError(f"<dict>: object[{k}].faces: integers, not {f.dtype}")
                f = np.ascontiguousarray(f, dtype=np.int64)
                # `normals` is an array of vertex normals, or the format's option ("file",
                # "smooth", "faceted"), which then applies to the arrays' mesh
                n = o.get("normals")
                if n is None or isinstance(n, str):
                    n = None
                else:
                    del o["normals"]
                    n = np.ascontiguousarray(n, dtype=np.float64)
                if v.ndim != 2 or f.ndim != 2 or (n is not None and n.ndim != 2):
                    raise SceneError(f"<dict>: object[{k}]: vertices, faces and normals are 2-D arrays")
                o["mesh"] = f"<array {len(meshes)}>"
                meshes.append((f"object[{k}]", v, f, n))
            out.append(o)
        d["object"] = out
    return Scene._from_json(json.dumps(d, default=_json_default), meshes, str(directory))


Scene.from_dict = staticmethod(_from_dict)

__all__ = ["Scene", "SceneError", "GoldenError", "Frame", "render", "raster", "gpu", "compare",
           "heatmap", "read_image", "references", "verify", "__version__"]


@dataclass
class Frame:
    """One computed frame: `image` (H x W x 3 linear I, float32 or, with dtype=, float64),
    `aov` (the terms emissive/ambient/diffuse/specular/background and normal as H x W x 3
    float32, triangle_id and object_id as H x W uint32 with 2**32 - 1 where nothing was hit,
    depth as H x W float32; None when not asked for), and `summary`, the record
    `refshade render --json` writes (`counts`, `timings` and `image_sha256` are its
    fields)."""

    image: np.ndarray
    aov: Optional[Dict[str, np.ndarray]]
    summary: Dict[str, Any]
    adapter: Optional[Dict[str, Any]] = None
    _tone: str = "{\"tone\": \"clamp\"}"

    @property
    def counts(self) -> Dict[str, Any]:
        return self.summary["counts"]

    @property
    def timings(self) -> Dict[str, float]:
        return self.summary["timings"]

    @property
    def image_sha256(self) -> str:
        """The CLI's checksum of the float32 image as rendered."""
        return self.summary["image_sha256"]

    @property
    def warnings(self) -> list:
        return self.summary["warnings"]

    def save(self, png: Union[str, Path, None] = None, exr: Union[str, Path, None] = None,
             aov_dir: Union[str, Path, None] = None, compression: str = "zip",
             png_encoding: str = "linear") -> None:
        """Writes the files `refshade render` writes: `png` (8-bit after the scene's tone
        mapping), `exr` (linear float RGB), `aov_dir` (the AOV EXRs), each atomically.
        `compression` is the EXRs' (`--exr-compression`): "zip" or "none"; `png_encoding`
        the PNG's values (`--png-encoding`): "linear" or "srgb" (a display preview)."""
        im = np.ascontiguousarray(self.image, dtype=np.float32)
        if png is not None or exr is not None:
            _refshade.save(im, self._tone, png=None if png is None else str(png),
                           exr=None if exr is None else str(exr), compression=compression,
                           png_encoding=png_encoding)
        if aov_dir is not None:
            if self.aov is None:
                raise ValueError("this frame has no AOVs (rendered with aov=False)")
            h, w = im.shape[:2]
            _refshade.save_aovs(self.aov, w, h, str(aov_dir), compression=compression)


def _frame(d: dict, dtype) -> Frame:
    image = d["image"]
    if np.dtype(dtype) == np.float64:
        image = image.astype(np.float64)
    elif np.dtype(dtype) != np.float32:
        raise ValueError(f"dtype {dtype}: float32 or float64")
    return Frame(image=image, aov=d["aov"], summary=json.loads(d["summary"]), _tone=d["tone"])


def render(scene: Scene, width: Optional[int] = None, height: Optional[int] = None,
           spp: Optional[int] = None, precision: str = "f64", truth: str = "mesh",
           threads: Optional[int] = None, aov: bool = True, dtype=np.float32) -> Frame:
    """The reference: a ray through every pixel's centre (spp x spp samples), the visible
    surface's interpolated normal, the illumination model evaluated in view space in
    `precision` ("f64" or "f32"); `truth="analytic"` shades the procedural shapes' true
    surfaces. The same bits as `refshade render` for any `threads`."""
    return _frame(_refshade.render(scene, width, height, spp, precision, truth, threads, aov), dtype)


def raster(scene: Scene, shading: Optional[str] = None, interpolation: Optional[str] = None,
           width: Optional[int] = None, height: Optional[int] = None,
           threads: Optional[int] = None, aov: bool = True, dtype=np.float32) -> Frame:
    """The rasterizer: `shading` "flat" | "gouraud" | "phong" (default: the scene's),
    `interpolation` "perspective" | "screen", in f32, through the same illumination code as
    the reference. The same bits as `refshade raster`."""
    return _frame(_refshade.raster(scene, shading, interpolation, width, height, threads, aov), dtype)


def gpu(scene: Scene, shading: Optional[str] = None, interpolation: Optional[str] = None,
        width: Optional[int] = None, height: Optional[int] = None,
        adapter: Optional[str] = None, backend: Optional[str] = None, aov: bool = True,
        dtype=np.float32) -> Frame:
    """The same shading models through the GPU's own pipeline (wgpu: `backend` "vulkan" |
    "gl" | "metal" | "dx12"; `adapter` a substring of its name); the bits of `refshade gpu`.
    The frame's `adapter` names what drew it. RuntimeError when no adapter is found."""
    d = _refshade.gpu(scene, shading, interpolation, width, height, adapter, backend, aov)
    f = _frame(d, dtype)
    f.adapter = json.loads(d["adapter"])
    return f


def _image(x: Union[Frame, np.ndarray], encoding: str = "linear", alpha: str = "over",
           background: Optional[Sequence[float]] = None, flip_y: bool = False) -> np.ndarray:
    """A Frame's image, or an array read as `refshade compare` reads a file of the same
    samples (uint8, uint16 or float; 3 channels, or 4 with straight alpha)."""
    if isinstance(x, Frame):
        return np.ascontiguousarray(x.image, dtype=np.float32)
    bg = None if background is None else [float(c) for c in background]
    image, _ = _refshade.image_from_array(np.ascontiguousarray(x), encoding, alpha, bg, flip_y)
    return image


def read_image(path: Union[str, Path], encoding: str = "linear", alpha: str = "over",
               background: Optional[Sequence[float]] = None, flip_y: bool = False) -> np.ndarray:
    """An image file read as `refshade compare` reads it — EXR, PFM, Radiance HDR, 8- and
    16-bit PNG, and the other formats the `image` crate reads — as an H x W x 3 float32
    array of linear values, row 0 at the top. `encoding` ("linear" or "srgb") applies to
    integer formats; `alpha` "over" composites an alpha channel over `background` (linear
    RGB, default black) in linear light (straight alpha for PNG, premultiplied for EXR),
    "ignore" drops it; `flip_y` reverses the rows (an image stored bottom row first)."""
    bg = None if background is None else [float(c) for c in background]
    image, _ = _refshade.read_image(str(path), encoding, alpha, bg, flip_y)
    return image


def _aov(x, given):
    if given is not None:
        return given
    return x.aov if isinstance(x, Frame) else None


def compare(test: Union[Frame, np.ndarray], reference: Union[Frame, np.ndarray],
            test_aov: Optional[Dict[str, np.ndarray]] = None,
            ref_aov: Optional[Dict[str, np.ndarray]] = None,
            ppd: float = 67.0, exposure: float = 1.0, encoding: str = "linear",
            reference_encoding: str = "linear", flip_y: bool = False, alpha: str = "over",
            background: Optional[Sequence[float]] = None,
            fail_above: Union[Dict[str, float], Sequence[str], None] = None) -> Dict[str, Any]:
    """The figures of `refshade compare --json`'s `comparison`: pixel statistics, SSIM and
    FLIP (at `ppd` pixels per degree, after multiplying by `exposure`), and with AOVs (a
    Frame's own, or `test_aov`/`ref_aov` dicts) the Mach band and highlight measures.

    Images are Frames or arrays, read as the command line reads files of the same samples:
    uint8, uint16 or float; 3 channels, or 4 whose straight alpha is composited over
    `background` (linear RGB, default black) when `alpha` is "over" and dropped when it is
    "ignore"; `encoding` / `reference_encoding` ("linear" or "srgb") decode integer arrays;
    `flip_y` reverses the test image's rows. `fail_above` ({"flip": 0.05} or
    ["flip=0.05"]) adds `failed`: the limits exceeded, as `--fail-above` reports them."""
    t = _image(test, encoding, alpha, background, flip_y)
    r = _image(reference, reference_encoding, alpha, background, False)
    limits = _limits(fail_above)
    c, _, failed = _refshade.compare(t, r, _aov(test, test_aov), _aov(reference, ref_aov), ppd,
                                     exposure, False, limits)
    out = json.loads(c)
    if fail_above is not None:
        out["failed"] = failed
    return out


def _limits(fail_above) -> list:
    if fail_above is None:
        return []
    if isinstance(fail_above, dict):
        return [f"{k}={v!r}" for k, v in fail_above.items()]
    return [str(x) for x in fail_above]


def heatmap(test: Union[Frame, np.ndarray], reference: Union[Frame, np.ndarray],
            test_aov: Optional[Dict[str, np.ndarray]] = None,
            ref_aov: Optional[Dict[str, np.ndarray]] = None,
            ppd: float = 67.0, exposure: float = 1.0, encoding: str = "linear",
            reference_encoding: str = "linear") -> np.ndarray:
    """The picture `refshade compare --heatmap` writes (the signed luminance difference, the
    absolute error and FLIP maps side by side with their colour bars), as H x W x 3 uint8."""
    t, r = _image(test, encoding), _image(reference, reference_encoding)
    _, picture, _ = _refshade.compare(t, r, _aov(test, test_aov), _aov(reference, ref_aov), ppd,
                                      exposure, True)
    return picture


def _paths(x) -> list:
    if isinstance(x, (str, Path)):
        return [str(x)]
    return [str(p) for p in x]


def references(scenes: Union[str, Path, Sequence[Union[str, Path]]], output: Union[str, Path],
               force: bool = False, prune: bool = False, shard: Optional[str] = None,
               threads: Optional[int] = None) -> Dict[str, Any]:
    """`refshade references SCENES -o OUTPUT`: the reference of every scene (files, or
    folders searched for *.toml) rendered into `output`, scenes up to date since the last
    run kept unless `force`; `shard="K/N"` renders one shard, `prune` removes the scenes no
    longer in the suite. Returns the manifest it wrote (`manifest.json`, as a dict). Raises
    GoldenError when a scene fails, naming it and the command that runs it again."""
    return json.loads(_refshade.references(_paths(scenes), str(output), force, prune, shard,
                                           threads))


def verify(renders: Union[str, Path], references: Union[str, Path],
           output: Union[str, Path, None] = None, render_pattern: Optional[str] = None,
           fail_above: Union[Dict[str, float], Sequence[str], None] = None,
           min_psnr: Optional[float] = None,
           warn_above: Union[Dict[str, float], Sequence[str], None] = None,
           tolerances: Union[str, Path, None] = None, baseline: Union[str, Path, None] = None,
           encoding: str = "linear", alpha: str = "over",
           background: Optional[Sequence[float]] = None, flip_y: bool = False,
           ppd: Optional[float] = None, exposure: float = 1.0,
           kink_threshold: Optional[float] = None,
           threads: Optional[int] = None) -> Dict[str, Any]:
    """`refshade verify RENDERS REFERENCES`: every scene of the reference folder judged, its
    render found by `render_pattern` (default "{name}.*"), by the thresholds given
    (`fail_above` as in compare; none at all: the default gate), a `tolerances` file and a
    `baseline` folder; renders read as `encoding`, `alpha`, `background`, `flip_y` say.
    Returns `verify.json` as a dict: `summary` (`scenes`, `pass`, `warn`, `fail`,
    `missing`, `error`), `scenes` (each with its `name`, `status`, `figures`, `failures` and
    `hints`: what to do next) and `unmatched`. With `output`, writes junit.xml,
    verify.json and index.html there too. A failing scene is in the result, not raised."""
    kw: Dict[str, Any] = {}
    if ppd is not None:
        kw["ppd"] = float(ppd)
    if kink_threshold is not None:
        kw["kink_threshold"] = float(kink_threshold)
    bg = None if background is None else [float(c) for c in background]
    return json.loads(_refshade.verify(
        str(renders), str(references), None if output is None else str(output),
        render_pattern, _limits(fail_above), min_psnr, _limits(warn_above),
        None if tolerances is None else str(tolerances),
        None if baseline is None else str(baseline), encoding, alpha, bg, flip_y,
        exposure=float(exposure), threads=threads, **kw))
