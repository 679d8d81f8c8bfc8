from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np

__version__: str

class SceneError(ValueError):
    """A scene that cannot be loaded; the message names the file, line and field."""

class Scene:
    """A loaded, validated scene (the scene format, a bare OBJ, or a glTF file)."""
    @staticmethod
    def load(path: Union[str, Path], camera: Optional[str] = None) -> Scene: ...
    @staticmethod
    def from_toml(text: str, directory: Union[str, Path] = ..., name: str = ...) -> Scene: ...
    @property
    def generated_toml(self) -> Optional[str]: ...
    @property
    def warnings(self) -> List[str]: ...
    @property
    def size(self) -> Tuple[int, int]: ...
    @property
    def triangle_count(self) -> int: ...
    @property
    def object_names(self) -> List[str]: ...
    @property
    def content_hash(self) -> str: ...

class Frame:
    image: np.ndarray
    aov: Optional[Dict[str, np.ndarray]]
    counts: Dict[str, Any]
    timings: Dict[str, float]
    image_sha256: str
    renderer: str
    warnings: List[str]
    def save(self, png: Union[str, Path, None] = None, exr: Union[str, Path, None] = None) -> None: ...

def render(scene: Scene, width: Optional[int] = None, height: Optional[int] = None,
           spp: Optional[int] = None, precision: str = "f64", truth: str = "mesh",
           threads: Optional[int] = None, aov: bool = True) -> Frame: ...
def raster(scene: Scene, shading: Optional[str] = None, interpolation: Optional[str] = None,
           width: Optional[int] = None, height: Optional[int] = None,
           threads: Optional[int] = None, aov: bool = True) -> Frame: ...
def compare(test: Union[Frame, np.ndarray], reference: Union[Frame, np.ndarray],
            ppd: float = 67.0, exposure: float = 1.0, encoding: str = "linear",
            reference_encoding: str = "linear") -> Dict[str, Any]: ...
