"""Denoise (FCL): remove noise from the selected scans in Blender with fcl_gpu.

Object mode, Object ▸ Clean Up ▸ Denoise (FCL), or F3 "Denoise (FCL)". Acts on every
selected mesh object, writes only vertex positions (one undo step), shows a progress bar
and stops with Esc, leaving the meshes as they were. The options (method, passes, relax,
backend) and their ranges come from `fcl_gpu.options()`, the ones the library checks.
"""

import threading
import time

import bpy
from bpy.props import EnumProperty, IntProperty

from . import core

bl_info = {
    "name": "Denoise (FCL)",
    "author": "fcl-gpu",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Object > Clean Up > Denoise (FCL)",
    "description": "Remove noise from scanned meshes (FCL, BNF or Taubin), keeping everything else",
    "doc_url": "https://github.com/fcl-gpu/fcl-gpu#blender",
    "category": "Mesh",
}

# The option lists from fcl_gpu, read once at registration (None when it is missing).
_OPTIONS = None
_IMPORT_ERROR = None


def _items(key):
    """EnumProperty items of an option's choices."""
    if _OPTIONS is None:
        return [("auto", "auto", "")] if key == "backend" else [("fcl", "FCL", "")]
    labels = {"fcl": "FCL", "bnf": "BNF", "taubin": "Taubin", "auto": "Auto", "gpu": "GPU", "cpu": "CPU"}
    return [(n, labels.get(n, n), d) for n, d in _OPTIONS[key]["choices"]]


def _range(key):
    return (_OPTIONS[key]["min"], _OPTIONS[key]["max"]) if _OPTIONS else (1, 1)


def _help(key):
    return _OPTIONS[key]["help"] if _OPTIONS else ""


class OBJECT_OT_fcl_denoise(bpy.types.Operator):
    """Remove noise from the selected meshes, keeping everything else on them"""

    bl_idname = "object.fcl_denoise"
    bl_label = "Denoise (FCL)"
    bl_options = {"REGISTER", "UNDO"}

    # Declared in register(), once fcl_gpu's option lists are known.
    __annotations__ = {}

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    def _options(self):
        o = {"method": self.method}
        if self.method == "fcl":
            o["passes"] = "auto" if self.passes_mode == "auto" else int(self.passes)
            o["relax"] = "auto" if self.relax == "auto" else 0
        return o

    def _jobs(self, context):
        """Every selected mesh's input; reports and None when there is nothing to do."""
        if _OPTIONS is None:
            self.report({"ERROR"}, f"Denoise (FCL): {_IMPORT_ERROR}")
            return None
        selected = list(context.selected_objects)
        if not selected:
            self.report({"ERROR"}, "Denoise (FCL): select a mesh object first")
            return None
        jobs, skipped = [], []
        for obj in selected:
            try:
                jobs.append(core.read(obj))
            except core.Unusable as e:
                skipped.append(str(e))
        for s in skipped:
            self.report({"WARNING"}, f"Denoise (FCL): skipped {s}")
        if not jobs:
            self.report({"ERROR"}, "Denoise (FCL): no mesh with faces selected")
            return None
        return jobs

    def _denoiser(self):
        fcl_gpu = core.import_fcl_gpu()
        return fcl_gpu, fcl_gpu.Denoiser(backend=self.backend)

    def _finish(self, jobs, results, seconds):
        for job, (vertices, info) in zip(jobs, results):
            core.write(job, vertices)
            # The command line's warnings, e.g. a CAD export of long thin triangles.
            for w in info.get("warnings", []):
                self.report({"WARNING"}, f"Denoise (FCL): {job.obj.name}: {w}")
        self.report({"INFO"}, core.summary([info for _, info in results], seconds))
        return {"FINISHED"}

    def execute(self, context):
        """The blocking run (redo panel, scripts, background Blender)."""
        jobs = self._jobs(context)
        if jobs is None:
            return {"CANCELLED"}
        wm = context.window_manager
        total = sum(len(j.faces) for j in jobs)
        wm.progress_begin(0, max(total, 1))
        core.cancel.clear()
        t0 = time.perf_counter()
        try:
            fcl_gpu, den = self._denoiser()
            results, before = [], 0
            for job in jobs:
                n = len(job.faces)

                def report(done, of, before=before, n=n):
                    wm.progress_update(before + (n * done) // max(of, 1))

                results.append(core.denoise(fcl_gpu, den, job, self._options(), report))
                before += n
        except core.Cancelled:
            self.report({"WARNING"}, "Denoise (FCL): cancelled, nothing changed")
            return {"CANCELLED"}
        except (ValueError, RuntimeError, OSError, ImportError) as e:
            self.report({"ERROR"}, f"Denoise (FCL): {e}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        return self._finish(jobs, results, time.perf_counter() - t0)

    def invoke(self, context, event):
        """From the menu: the run in a worker thread, Esc stops it, the bar follows it."""
        if bpy.app.background or context.window is None:
            return self.execute(context)
        jobs = self._jobs(context)
        if jobs is None:
            return {"CANCELLED"}
        self._jobs_run = jobs
        self._state = {"done": 0, "total": max(sum(len(j.faces) for j in jobs), 1)}
        self._results = None
        self._error = None
        core.cancel.clear()
        options = self._options()
        self._t0 = time.perf_counter()

        def work():
            try:
                fcl_gpu, den = self._denoiser()
                out, before = [], 0
                for job in jobs:
                    n = len(job.faces)

                    def report(done, of, before=before, n=n):
                        self._state["done"] = before + (n * done) // max(of, 1)

                    out.append(core.denoise(fcl_gpu, den, job, options, report))
                    before += n
                self._results = out
            except BaseException as e:  # reported on the main thread
                self._error = e

        wm = context.window_manager
        wm.progress_begin(0, self._state["total"])
        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        context.workspace.status_text_set("Denoise (FCL): running, Esc to stop")
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            core.cancel.set()
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        wm = context.window_manager
        wm.progress_update(self._state["done"])
        if self._thread.is_alive():
            return {"RUNNING_MODAL"}
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        e = self._error
        if isinstance(e, core.Cancelled):
            self.report({"WARNING"}, "Denoise (FCL): cancelled, nothing changed")
            return {"CANCELLED"}
        if e is not None:
            self.report({"ERROR"}, f"Denoise (FCL): {e}")
            return {"CANCELLED"}
        return self._finish(self._jobs_run, self._results, time.perf_counter() - self._t0)

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "method")
        col = layout.column()
        col.enabled = self.method == "fcl"
        row = col.row()
        row.prop(self, "passes_mode", expand=True)
        sub = row.row()
        sub.enabled = self.passes_mode == "count"
        sub.prop(self, "passes")
        col.prop(self, "relax", expand=True)
        col.prop(self, "backend")


def _menu(self, context):
    self.layout.operator(OBJECT_OT_fcl_denoise.bl_idname)


def register():
    global _OPTIONS, _IMPORT_ERROR
    try:
        _OPTIONS = core.import_fcl_gpu().options()
    except ImportError as e:
        _OPTIONS, _IMPORT_ERROR = None, e
    lo, hi = _range("passes")
    OBJECT_OT_fcl_denoise.__annotations__ = {
        "method": EnumProperty(
            name="Method", items=_items("method"), default=_OPTIONS["method"]["default"] if _OPTIONS else "fcl"
        ),
        "passes_mode": EnumProperty(
            name="Passes",
            items=[("auto", "Auto", _help("passes")), ("count", "Count", "A fixed number of passes")],
            default="auto",
        ),
        "passes": IntProperty(name="Count", min=lo, max=hi, default=lo, description=_help("passes")),
        "relax": EnumProperty(
            name="Relax",
            items=[("auto", "Auto", _help("relax")), ("off", "Off", "Never move vertices along the surface")],
            default="auto",
        ),
        "backend": EnumProperty(
            name="Backend", items=_items("backend"), default=_OPTIONS["backend"]["default"] if _OPTIONS else "auto"
        ),
    }
    bpy.utils.register_class(OBJECT_OT_fcl_denoise)
    bpy.types.VIEW3D_MT_object_cleanup.append(_menu)


def unregister():
    bpy.types.VIEW3D_MT_object_cleanup.remove(_menu)
    bpy.utils.unregister_class(OBJECT_OT_fcl_denoise)
