"""What the operator does, without the operator: a mesh object's positions and triangles
out of Blender, `fcl_gpu` on them, the positions back. Everything else on the mesh (UVs,
colours, vertex groups, materials, polygons, modifiers, custom normals) is left alone.

Shape keys: the active key is denoised (the basis when it is the active one), the others
are left as they are. Modifiers are not applied: the denoiser reads the mesh data itself.
"""

import os
import sys
import threading
from dataclasses import dataclass
from typing import Any, Callable, List, Optional

import numpy as np

VENDOR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "vendor")


def import_fcl_gpu():
    """`fcl_gpu`, vendored in the add-on's `vendor/` folder (the release zip) or installed
    in Blender's Python; ImportError says how to get it."""
    if os.path.isdir(VENDOR) and VENDOR not in sys.path:
        sys.path.insert(0, VENDOR)
    try:
        import fcl_gpu  # noqa: F401
    except ImportError as e:
        raise ImportError(
            "the fcl_gpu package is missing: install the add-on zip from "
            "scripts/blender-addon build, or pip install fcl_gpu into Blender's Python "
            f"({sys.executable}): {e}"
        ) from e
    return fcl_gpu


class Cancelled(Exception):
    """The user pressed Esc (or a caller asked to stop): nothing was changed."""


class Unusable(Exception):
    """This object cannot be denoised; the message says why, in a user's words."""


# Set to stop a running denoise at its next progress report (Esc in the modal operator).
cancel = threading.Event()
# Called with (done, total) on every progress report, from whichever thread runs it.
listeners: List[Callable[[int, int], None]] = []


@dataclass
class Job:
    """One object's input: positions (float32, n × 3) and triangles (int64, m × 3)."""

    obj: Any
    key: Any
    vertices: np.ndarray
    faces: np.ndarray


def read(obj) -> Job:
    """The positions (of the active shape key, if any) and the loop triangles of `obj`."""
    if obj.type != "MESH":
        raise Unusable(f"{obj.name} is not a mesh ({obj.type.lower()})")
    me = obj.data
    if len(me.polygons) == 0 or len(me.vertices) < 3:
        raise Unusable(f"{obj.name}: the mesh has no faces")
    key = obj.active_shape_key if me.shape_keys else None
    n = len(me.vertices)
    co = np.empty(n * 3, dtype=np.float32)
    (key.data if key is not None else me.vertices).foreach_get("co", co)
    # Quads and n-gons as Blender triangulates them, for the denoiser only.
    me.calc_loop_triangles()
    tri = np.empty(len(me.loop_triangles) * 3, dtype=np.int64)
    me.loop_triangles.foreach_get("vertices", tri)
    return Job(obj, key, co.reshape(n, 3), tri.reshape(-1, 3))


def write(job: Job, vertices: np.ndarray) -> None:
    """Only the positions, where they were read from."""
    flat = np.ascontiguousarray(vertices, dtype=np.float32).ravel()
    (job.key.data if job.key is not None else job.obj.data.vertices).foreach_set("co", flat)
    job.obj.data.update()


def denoise(
    fcl_gpu,
    denoiser,
    job: Job,
    options: dict,
    report: Optional[Callable[[int, int], None]] = None,
):
    """(vertices, info) for one job; Cancelled when `cancel` is set at a progress report."""

    def progress(_stage: str, done: int, total: int) -> None:
        if cancel.is_set():
            raise Cancelled()
        for f in listeners:
            f(done, total)
        if report is not None:
            report(done, total)
        if cancel.is_set():
            raise Cancelled()

    if cancel.is_set():
        raise Cancelled()
    return denoiser.denoise(job.vertices, job.faces, progress=progress, details=True, **options)


def summary(infos: List[dict], seconds: float) -> str:
    """One line, as the command line's summary: what ran, faces, passes, seconds."""
    faces = sum(i["faces"] for i in infos)
    method = infos[0]["method"].upper() if infos[0]["method"] != "taubin" else "Taubin"
    backend = infos[0]["backend"]
    passes = [i["passes"] for i in infos if i["passes"] is not None]
    what = f"{method} ({backend})" if method == "FCL" else method
    objs = f"{len(infos)} meshes, " if len(infos) > 1 else ""
    p = ""
    if passes:
        p = f", {passes[0]} pass(es)" if len(set(passes)) == 1 else f", {min(passes)}–{max(passes)} passes"
    return f"{what}: {objs}{faces} faces{p}, {seconds:.2f} s"
