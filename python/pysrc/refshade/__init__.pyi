from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

__version__: str

ImageLike = Union["Frame", np.ndarray]

class SceneError(ValueError):
    """A scene that cannot be loaded; the message names the file, line and field."""

class GoldenError(RuntimeError):
    """A golden-image run that could not be done, or a reference set with failed scenes."""

class Scene:
    """A loaded, validated scene (the scene format, a bare OBJ, or a glTF file)."""
    @staticmethod
    def load(path: Union[str, Path], camera: Optional[str] = None) -> Scene:
        """A scene file, an OBJ (a bare mesh) or a glTF file (`camera`: an index, a camera's
        or its node's name, or "frame")."""
    @staticmethod
    def from_toml(text: str, directory: Union[str, Path] = ..., name: str = ...) -> Scene:
        """A scene file's text; mesh paths relative to `directory`."""
    @staticmethod
    def from_dict(d: Dict[str, Any], directory: Union[str, Path] = ".") -> Scene:
        """The scene format's tables as dicts and lists; an object may give `vertices`
        (N x 3), `faces` (M x 3 integers) and `normals` (N x 3, or the format's option)."""
    def to_toml(self, path: Union[str, Path, None] = None) -> str:
        """The scene file's text; with meshes from arrays, written to `path` with the
        meshes as OBJ files in STEM-meshes/ beside it."""
    @property
    def generated_toml(self) -> Optional[str]:
        """The scene refshade made (a bare mesh, a glTF file), as a scene file."""
    @property
    def warnings(self) -> List[str]:
        """Non-fatal problems found while loading."""
    @property
    def size(self) -> Tuple[int, int]:
        """[render]'s width and height."""
    @property
    def triangle_count(self) -> int:
        """All objects' triangles."""
    @property
    def object_names(self) -> List[str]:
        """The objects' names, in file order (triangle ids count through them)."""
    @property
    def content_hash(self) -> str:
        """The SHA-256 of the scene's file or text."""

class Frame:
    """A computed frame: `image` H x W x 3 (linear I), `aov` (a dict of arrays, or None),
    `summary` (the record `refshade render --json` writes)."""
    image: np.ndarray
    """H x W x 3, linear I, row 0 at the top (float32, or float64 with dtype=)."""
    aov: Optional[Dict[str, np.ndarray]]
    """emissive, ambient, diffuse, specular, background, normal: H x W x 3 float32;
    triangle_id, object_id: H x W uint32 (2**32 - 1: nothing hit); depth: H x W float32."""
    summary: Dict[str, Any]
    """The record `refshade render --json` writes."""
    adapter: Optional[Dict[str, Any]]  # gpu() frames: the adapter that drew it
    @property
    def counts(self) -> Dict[str, Any]:
        """What the renderer counted (rays or fragments, illumination evaluations, ...)."""
    @property
    def timings(self) -> Dict[str, float]:
        """build_s and render_s, seconds (load_s and write_s: 0, the call does neither)."""
    @property
    def image_sha256(self) -> str:
        """The CLI's SHA-256 of the float32 image as rendered."""
    @property
    def warnings(self) -> List[str]:
        """The scene's warnings."""
    def save(self, png: Union[str, Path, None] = None, exr: Union[str, Path, None] = None,
             aov_dir: Union[str, Path, None] = None, compression: str = "zip",
             png_encoding: str = "linear") -> None:
        """The files `refshade render` writes: PNG (after the scene's tone mapping), EXR,
        the AOV folder; each atomically. `compression` is the EXRs' ("zip" or "none"),
        `png_encoding` the PNG's values ("linear" or "srgb")."""

def render(scene: Scene, width: Optional[int] = None, height: Optional[int] = None,
           spp: Optional[int] = None, precision: str = "f64", truth: str = "mesh",
           threads: Optional[int] = None, aov: bool = True, dtype: Any = ...) -> Frame:
    """The ray-cast reference, the bits of `refshade render`."""
def raster(scene: Scene, shading: Optional[str] = None, interpolation: Optional[str] = None,
           width: Optional[int] = None, height: Optional[int] = None,
           threads: Optional[int] = None, aov: bool = True, dtype: Any = ...) -> Frame:
    """The rasterizer (flat, Gouraud, Phong; f32), the bits of `refshade raster`."""
def gpu(scene: Scene, shading: Optional[str] = None, interpolation: Optional[str] = None,
        width: Optional[int] = None, height: Optional[int] = None,
        adapter: Optional[str] = None, backend: Optional[str] = None, aov: bool = True,
        dtype: Any = ...) -> Frame:
    """The GPU's own pipeline (wgpu), the bits of `refshade gpu`."""
def compare(test: ImageLike, reference: ImageLike,
            test_aov: Optional[Dict[str, np.ndarray]] = None,
            ref_aov: Optional[Dict[str, np.ndarray]] = None,
            ppd: float = 67.0, exposure: float = 1.0, encoding: str = "linear",
            reference_encoding: str = "linear", flip_y: bool = False, alpha: str = "over",
            background: Optional[Sequence[float]] = None,
            fail_above: Union[Dict[str, float], Sequence[str], None] = None) -> Dict[str, Any]:
    """`refshade compare --json`'s `comparison`: pixel statistics, SSIM, FLIP, and with
    AOVs the Mach band and highlight measures; arrays read as the CLI reads files (uint8,
    uint16 or float, RGB or RGBA); with `fail_above`, `failed` lists the limits exceeded."""
def read_image(path: Union[str, Path], encoding: str = "linear", alpha: str = "over",
               background: Optional[Sequence[float]] = None, flip_y: bool = False) -> np.ndarray:
    """An image file (every format `refshade compare` reads) as H x W x 3 float32, linear."""
def heatmap(test: ImageLike, reference: ImageLike,
            test_aov: Optional[Dict[str, np.ndarray]] = None,
            ref_aov: Optional[Dict[str, np.ndarray]] = None,
            ppd: float = 67.0, exposure: float = 1.0, encoding: str = "linear",
            reference_encoding: str = "linear") -> np.ndarray:
    """The picture `refshade compare --heatmap` writes, H x W x 3 uint8."""
def references(scenes: Union[str, Path, Sequence[Union[str, Path]]], output: Union[str, Path],
               force: bool = False, prune: bool = False, shard: Optional[str] = None,
               threads: Optional[int] = None) -> Dict[str, Any]:
    """`refshade references`: the references rendered into `output`; the manifest written."""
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
    """`refshade verify`: every scene judged; `verify.json` as a dict."""
