"""refshade in Python: reference images of the classic local illumination models, the
rasterizer's flat, Gouraud and Phong shading, and every measure of the one against the
other, as NumPy arrays in the same process.

    import refshade
    scene = refshade.Scene.load("scenes/default.toml")
    ref = refshade.render(scene)                  # the ray-cast reference (f64 shading)
    test = refshade.raster(scene, shading="gouraud")
    print(refshade.compare(test, ref)["flip"]["mean"])

Images are H x W x 3 float32 arrays of linear values I (row 0 at the top), the bits the
command line writes to its EXR. Rendering and measuring release the GIL.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Optional, Union

import numpy as np

from . import _refshade
from ._refshade import Scene, SceneError, __version__

__all__ = ["Scene", "SceneError", "Frame", "render", "raster", "compare", "__version__"]


@dataclass
class Frame:
    """One computed frame: `image` (H x W x 3 float32, linear I), `aov` (the terms
    emissive/ambient/diffuse/specular/background and normal as H x W x 3, triangle_id and
    object_id as H x W uint32 with 2**32 - 1 where nothing was hit, depth as H x W float32;
    None when not asked for), `counts` and `timings` (as `refshade render --json` names
    them), `image_sha256` (the CLI's checksum of the float image)."""

    image: np.ndarray
    aov: Optional[Dict[str, np.ndarray]]
    counts: Dict[str, Any]
    timings: Dict[str, float]
    image_sha256: str
    renderer: str
    warnings: list = field(default_factory=list)
    _tone: str = "{\"tone\": \"clamp\"}"

    def save(self, png: Union[str, Path, None] = None, exr: Union[str, Path, None] = None) -> None:
        """Writes the image as the CLI does: `png` 8-bit after the scene's tone mapping,
        `exr` linear float RGB (both together, atomically)."""
        _refshade.save(np.ascontiguousarray(self.image, dtype=np.float32), self._tone,
                       png=None if png is None else str(png),
                       exr=None if exr is None else str(exr))


def _frame(d: dict) -> Frame:
    return Frame(
        image=d["image"],
        aov=d["aov"],
        counts=json.loads(d["counts"]),
        timings=json.loads(d["timings"]),
        image_sha256=d["image_sha256"],
        renderer=d["renderer"],
        warnings=list(d["warnings"]),
        _tone=d["tone"],
    )


def render(scene: Scene, width: Optional[int] = None, height: Optional[int] = None,
           spp: Optional[int] = None, precision: str = "f64", truth: str = "mesh",
           threads: Optional[int] = None, aov: bool = True) -> Frame:
    """The reference: a ray through every pixel's centre (spp x spp samples), the visible
    surface's interpolated normal, the illumination model evaluated in view space in
    `precision` ("f64" or "f32"); `truth="analytic"` shades the procedural shapes' true
    surfaces. The same bits as `refshade render` for any `threads`."""
    return _frame(_refshade.render(scene, width, height, spp, precision, truth, threads, aov))


def raster(scene: Scene, shading: Optional[str] = None, interpolation: Optional[str] = None,
           width: Optional[int] = None, height: Optional[int] = None,
           threads: Optional[int] = None, aov: bool = True) -> Frame:
    """The rasterizer: `shading` "flat" | "gouraud" | "phong" (default: the scene's),
    `interpolation` "perspective" | "screen", in f32, through the same illumination code as
    the reference. The same bits as `refshade raster`."""
    return _frame(_refshade.raster(scene, shading, interpolation, width, height, threads, aov))


def _image(x: Union[Frame, np.ndarray], encoding: str) -> np.ndarray:
    a = x.image if isinstance(x, Frame) else np.asarray(x)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"an image is H x W x 3 (or 4: alpha dropped); got shape {a.shape}")
    a = a[:, :, :3]
    if a.dtype == np.uint8:
        a = a.astype(np.float32) / 255.0
        if encoding == "srgb":
            a = np.where(a <= 0.04045, a / 12.92, ((a + 0.055) / 1.055) ** 2.4).astype(np.float32)
        elif encoding != "linear":
            raise ValueError(f"encoding {encoding!r}: 'linear' or 'srgb'")
    elif np.issubdtype(a.dtype, np.floating):
        if encoding != "linear":
            raise ValueError("a float image is linear; encoding applies to uint8 images")
    else:
        raise ValueError(f"an image is float or uint8, not {a.dtype}")
    return np.ascontiguousarray(a, dtype=np.float32)


def compare(test: Union[Frame, np.ndarray], reference: Union[Frame, np.ndarray],
            ppd: float = 67.0, exposure: float = 1.0, encoding: str = "linear",
            reference_encoding: str = "linear") -> Dict[str, Any]:
    """The figures of `refshade compare --json`'s `comparison` (pixel statistics, SSIM,
    FLIP at `ppd` pixels per degree after multiplying by `exposure`) for two images: Frames
    or arrays (float linear, or uint8 with `encoding` "linear" or "srgb")."""
    t = _image(test, encoding)
    r = _image(reference, reference_encoding)
    return json.loads(_refshade.compare(t, r, ppd, exposure))
