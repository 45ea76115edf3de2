"""Mesh denoising with FCL filtering coefficients: numpy in, numpy out.

    >>> import fcl_gpu
    >>> noisy = fcl_gpu.add_noise(V, F, "iso:0.3", seed=0)
    >>> clean = fcl_gpu.denoise(noisy, F)          # what `fcl-gpu denoise` does
    >>> fcl_gpu.metrics(clean, V, F)["E_a"]        # mean face-normal error, degrees

`denoise` with no options gives, bit for bit, what the command line `fcl-gpu denoise`
writes for the same mesh. A `Denoiser` keeps the model, the device and its compiled
kernels for many meshes. `read(path)` keeps everything else in a file (materials, UVs,
PLY properties...) so that `.write(path, vertices)` rewrites only the positions.

Errors: wrong shapes or dtypes, NaN/Inf coordinates, indices out of range, no triangles
and options out of range raise ValueError; a missing file FileNotFoundError; no usable
GPU with backend="gpu" RuntimeError. The GIL is released while the work runs, and Ctrl-C
stops it (between chunks of patches on the CPU).
"""

import os
import tempfile
from typing import Any, Callable, Dict, Optional, Union

import numpy as np


def _quiet_mesa() -> None:
    """Mesa's Vulkan drivers complain on every device creation without XDG_RUNTIME_DIR
    (containers, CI): point it at a private folder, as the command line does; a value the
    user set is left alone."""
    if "XDG_RUNTIME_DIR" in os.environ or not hasattr(os, "getuid"):
        return
    d = os.path.join(tempfile.gettempdir(), f"fcl-gpu-runtime-{os.getuid()}")
    try:
        os.makedirs(d, mode=0o700, exist_ok=True)
        os.chmod(d, 0o700)
        os.environ["XDG_RUNTIME_DIR"] = d
    except OSError:
        pass


_quiet_mesa()

from . import _native  # noqa: E402
from ._native import MeshFile, Model, __version__  # noqa: E402

__all__ = [
    "Denoiser",
    "options",
    "Model",
    "MeshFile",
    "add_noise",
    "bnf",
    "denoise",
    "denoise_open3d",
    "denoise_trimesh",
    "metrics",
    "noise_stats",
    "read",
    "taubin",
    "__version__",
]

Progress = Callable[[str, int, int], Any]


def _count(name: str, value: Union[str, int]) -> str:
    """'auto' or a whole number, as the command line takes it."""
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, float)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name}: 'auto' or a whole number, got {value!r}")
    return str(int(value))


def _vertices(v: Any, what: str = "vertices") -> np.ndarray:
    a = np.asarray(v)
    if a.dtype not in (np.float32, np.float64):
        raise ValueError(f"{what}: float32 or float64 coordinates are needed, got dtype {a.dtype}")
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{what}: an array of shape (n, 3) is needed, got shape {a.shape}")
    return a


def _faces(f: Any) -> np.ndarray:
    a = np.asarray(f)
    if not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"faces: integer vertex indices are needed, got dtype {a.dtype}")
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"faces: an array of shape (m, 3) (triangles) is needed, got shape {a.shape}")
    return a


class Denoiser:
    """A model, the device it runs on and its compiled kernels, kept for many meshes.

    model: a `Model` (default: the built-in models, as the command line's: a mesh made
        largely of long thin triangles gets the one trained on such CAD parts).
    backend: "auto" (a hardware GPU when there is one, else the CPU reference: a software
    GPU such as lavapipe is slower than the CPU), "gpu" (any GPU; RuntimeError without
    one) or "cpu".

    One Denoiser (and one Model) may be shared by many threads, a thread pool over scans
    say: each call's result equals a lone call's. On the CPU the calls run in parallel; on
    the GPU they take the device in turn. The GIL is released while a call works or waits.
    """

    def __init__(self, model: Optional[Model] = None, backend: str = "auto") -> None:
        self._d = _native.Denoiser(model, backend)

    @property
    def adapter(self) -> Optional[str]:
        """The GPU adapter in use, or None on the CPU."""
        return self._d.adapter

    @property
    def is_gpu(self) -> bool:
        """Whether FCL runs on a GPU."""
        return self._d.is_gpu

    @property
    def note(self) -> Optional[str]:
        """Why backend="auto" chose the CPU, when it did."""
        return self._d.note

    def denoise(
        self,
        vertices: Any,
        faces: Any,
        *,
        method: str = "fcl",
        passes: Union[str, int] = "auto",
        relax: Union[str, int] = "auto",
        vertex_iters: Optional[int] = None,
        normal_iters: Optional[int] = None,
        progress: Optional[Progress] = None,
        tangential: Optional[float] = None,
        details: bool = False,
    ) -> Any:
        """Denoised vertices, a new array of the input's dtype; see `fcl_gpu.denoise`.

        With details=True, `(vertices, info)`: info says what ran, as the command line's
        summary line does ("method", "backend", "faces", "passes" (None for BNF and
        Taubin), "relaxed" (None unless relax="auto"; False also where a nearly clean part of long thin
        triangles got one plain pass before the rule looked), "slivers_model" (None for BNF
        and Taubin; True where the default model handed a mesh made largely of long thin
        triangles to the built-in model trained on such parts, as the command line does),
        "seconds", "warnings": what
        the command line warns about before the work, e.g. a mesh of long thin triangles that
        FCL can distort).
        """
        return self._d.denoise(
            _vertices(vertices),
            _faces(faces),
            method,
            _count("passes", passes),
            _count("relax", relax),
            vertex_iters,
            normal_iters,
            progress,
            tangential,
            details,
        )

    def __repr__(self) -> str:
        return repr(self._d)


def options() -> Dict[str, Dict[str, Any]]:
    """What each denoise option takes, for a user interface: "method" and "backend" with
    their (name, description) choices, "passes" and "relax" with their ranges besides
    "auto", and every default. The same lists and ranges `denoise` checks against."""
    return _native.options()


def denoise(
    vertices: Any,
    faces: Any,
    *,
    method: str = "fcl",
    passes: Union[str, int] = "auto",
    relax: Union[str, int] = "auto",
    backend: str = "auto",
    model: Optional[Model] = None,
    vertex_iters: Optional[int] = None,
    normal_iters: Optional[int] = None,
    progress: Optional[Progress] = None,
    tangential: Optional[float] = None,
) -> np.ndarray:
    """Remove noise from a triangle mesh: the denoised vertices, a new array.

    vertices: float32 or float64, shape (n, 3); the result has the same dtype and shape.
    faces: integers, shape (m, 3).

    The defaults are the command line's, and the result equals what `fcl-gpu denoise`
    writes for the same mesh and options, bit for bit:

    method: "fcl" (the built-in FCL model unless `model` is given), "bnf" (bilateral
        normal filtering, the classic baseline) or "taubin" (Taubin λ|μ smoothing).
    passes: FCL passes, a count (1-64) or "auto" (another pass after heavy predicted
        noise or on a piecewise-flat surface, up to 4, the fourth only where the normals
        settle).
    relax: FCL tangential relaxation rounds per pass (0-100; 0: off), or "auto" (one
        round when the input shows noise along the surface).
    tangential: the share of the way (0-0.5) each vertex iteration also slides vertices
        along the surface towards an even spacing (default 0, as the command line's
        --tangential: vertices move along the surface's normals only; 0.1 gives heavy
        noise a cleaner surface but moves vertices away from where they were).
    backend: where FCL runs: "auto" (a hardware GPU when there is one, else the CPU),
        "gpu" (RuntimeError without a usable GPU) or "cpu".
    model: a `Model` (`Model.load(path)`); default: the built-in models (`Model.builtin()`,
        and for a mesh made largely of long thin triangles the one trained on such parts).
    vertex_iters: vertex update iterations (0-10000; default 10 for BNF, 10 per FCL pass).
    normal_iters: BNF normal filtering iterations (1-10000, default 20).
    progress: called as progress(stage, done, total) while it works, e.g. to drive a tqdm
        bar; an exception it raises stops the run.

    Raises ValueError on bad arrays (shape, dtype, NaN/Inf, indices out of range, no
    triangles) or options out of range; KeyboardInterrupt on Ctrl-C.
    """
    return Denoiser(model, backend).denoise(
        vertices,
        faces,
        method=method,
        passes=passes,
        relax=relax,
        vertex_iters=vertex_iters,
        normal_iters=normal_iters,
        progress=progress,
        tangential=tangential,
    )


def bnf(vertices: Any, faces: Any, *, normal_iters: int = 20, vertex_iters: int = 10) -> np.ndarray:
    """Bilateral normal filtering (Zheng et al. 2011), as `fcl-gpu denoise --method bnf`."""
    return _native.bnf(_vertices(vertices), _faces(faces), normal_iters, vertex_iters)


def taubin(
    vertices: Any, faces: Any, *, lambda_: float = 0.5, mu: float = -0.53, steps: int = 10
) -> np.ndarray:
    """Taubin λ|μ smoothing (uniform weights; MeshLab's defaults), as `--method taubin`."""
    return _native.taubin(_vertices(vertices), _faces(faces), lambda_, mu, steps)


def add_noise(vertices: Any, faces: Any, spec: str, seed: int = 0) -> np.ndarray:
    """A noisy copy of the vertices, as `fcl-gpu noise --noise SPEC --seed SEED`.

    spec: a noise spec string, magnitudes × the mean edge length: "normal:0.3" (Gaussian
    along the normals), "iso:0.3" (in random directions), "imp:0.5" (50% of the vertices
    moved), "normal:0.2+imp:0.2" (mixed), "corr:0.3" (spatially correlated), "view:0.3",
    "view:0.6@10" (bumps 10 edges wide, along one viewing axis), "depth:0.3" (a depth
    sensor), "view:0.5@10+axis:0.4" (a depth scan's mix: a wide and a per-vertex part, both
    along the viewing axis). `noise_stats` says which matches a scan.
    """
    return _native.add_noise(_vertices(vertices), _faces(faces), spec, seed)


def metrics(vertices: Any, clean_vertices: Any, faces: Any) -> Dict[str, float]:
    """E_a (mean face-normal angle, degrees), E_v and E_s of a result against the clean
    mesh with the same faces, as `fcl-gpu eval` computes them (also skipped_faces)."""
    return _native.metrics(
        _vertices(vertices), _vertices(clean_vertices, "clean_vertices"), _faces(faces)
    )


def noise_stats(vertices: Any, clean_vertices: Any, faces: Any) -> Dict[str, Any]:
    """What noise a scan holds against its ground truth (the same vertices and faces), as
    `fcl-gpu eval --noise-stats`: "rms", "rms_normal", "rms_tangential" (× the clean mesh's
    mean edge), "axis_share" (of the squared displacement along "axis"; 1 for a depth
    sensor's view axis, about 1/3 for no preferred direction) and "ring_correlation"
    ({1: c, 2: c, 4: c, 8: c}, the normal displacement's correlation k rings apart: near 0
    for per-vertex noise, high for noise many edges wide). To pick the noise spec that
    matches a scanner: compare with `noise_stats(add_noise(clean, F, spec), clean, F)`."""
    return _native.noise_stats(
        _vertices(vertices), _vertices(clean_vertices, "clean_vertices"), _faces(faces)
    )


def read(path: Any) -> MeshFile:
    """Read a mesh file (.glb .gltf .obj .ply .off .stl): `.vertices`, `.faces` and
    `.write(path, vertices, force=False)`, which rewrites only the positions and keeps
    everything else (materials, UVs, seams, PLY properties, glTF nodes...)."""
    return _native.read(os.fspath(path))


def denoise_trimesh(mesh: Any, **options: Any) -> Any:
    """A denoised copy of a `trimesh.Trimesh` (options as for `denoise`): only the vertex
    positions are new; faces, colours, texture coordinates and metadata are the input's."""
    v = denoise(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces), **options)
    # A copy keeps the visuals and metadata a fresh Trimesh would drop.
    out = mesh.copy()
    out.vertices = v
    return out


def denoise_open3d(mesh: Any, **options: Any) -> Any:
    """A denoised copy of an `open3d.geometry.TriangleMesh` (options as for `denoise`)."""
    import open3d

    out = open3d.geometry.TriangleMesh(mesh)
    v = denoise(np.asarray(mesh.vertices), np.asarray(mesh.triangles), **options)
    out.vertices = open3d.utility.Vector3dVector(v)
    out.compute_vertex_normals()
    return out
