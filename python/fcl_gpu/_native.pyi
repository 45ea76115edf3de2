"""Type stubs of the Rust extension (the public API is `fcl_gpu`, which wraps it)."""

from os import PathLike
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Union

import numpy as np
import numpy.typing as npt

__version__: str

class Model:
    """An FCL model: the built-in one or a file."""

    @staticmethod
    def builtin() -> "Model": ...
    @staticmethod
    def load(path: Union[str, PathLike[str]]) -> "Model": ...
    @property
    def name(self) -> str: ...
    @property
    def parameters(self) -> int: ...

class Denoiser:
    def __init__(self, model: Optional[Model] = None, backend: str = "auto") -> None: ...
    @property
    def adapter(self) -> Optional[str]: ...
    @property
    def is_gpu(self) -> bool: ...
    @property
    def note(self) -> Optional[str]: ...
    @property
    def model_name(self) -> str: ...
    def denoise(
        self,
        vertices: npt.NDArray[np.floating[Any]],
        faces: npt.NDArray[np.integer[Any]],
        method: str = "fcl",
        passes: str = "auto",
        relax: str = "auto",
        vertex_iters: Optional[int] = None,
        normal_iters: Optional[int] = None,
        progress: Optional[Callable[[str, int, int], Any]] = None,
        tangential: Optional[float] = None,
        details: bool = False,
    ) -> Any: ...

class MeshFile:
    """A mesh file kept whole: `write` rewrites only the positions."""

    @property
    def vertices(self) -> npt.NDArray[np.float32]: ...
    @property
    def faces(self) -> npt.NDArray[np.int64]: ...
    @property
    def warnings(self) -> List[str]: ...
    @property
    def path(self) -> Path: ...
    def write(
        self,
        path: Union[str, PathLike[str]],
        vertices: npt.NDArray[np.floating[Any]],
        force: bool = False,
    ) -> List[Path]: ...

def bnf(
    vertices: npt.NDArray[np.floating[Any]],
    faces: npt.NDArray[np.integer[Any]],
    normal_iters: Optional[int] = None,
    vertex_iters: Optional[int] = None,
) -> npt.NDArray[np.floating[Any]]: ...
def taubin(
    vertices: npt.NDArray[np.floating[Any]],
    faces: npt.NDArray[np.integer[Any]],
    lambda_: Optional[float] = None,
    mu: Optional[float] = None,
    steps: Optional[int] = None,
) -> npt.NDArray[np.floating[Any]]: ...
def add_noise(
    vertices: npt.NDArray[np.floating[Any]],
    faces: npt.NDArray[np.integer[Any]],
    spec: str,
    seed: int = 0,
) -> npt.NDArray[np.floating[Any]]: ...
def metrics(
    vertices: npt.NDArray[np.floating[Any]],
    clean_vertices: npt.NDArray[np.floating[Any]],
    faces: npt.NDArray[np.integer[Any]],
) -> Dict[str, float]: ...
def noise_stats(
    vertices: npt.NDArray[np.floating[Any]],
    clean_vertices: npt.NDArray[np.floating[Any]],
    faces: npt.NDArray[np.integer[Any]],
) -> Dict[str, Any]: ...
def read(path: Union[str, PathLike[str]]) -> MeshFile: ...
def options() -> Dict[str, Dict[str, Any]]: ...
