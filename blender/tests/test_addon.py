"""The add-on in a real Blender (run by .ci/run through scripts/blender-addon test):

    xvfb-run -a blender --factory-startup --python blender/tests/test_addon.py -- FCL_GPU_BIN OUT_DIR

In a window (Xvfb), not with -b: Blender's undo needs one. Blender quits when it is done.

The sample cube imported, denoised with the defaults (CPU), its positions equal to
`fcl-gpu denoise --backend cpu` on the same file bit for bit; UVs and a vertex group the test
adds survive; undo restores the noisy positions; a non-mesh selection and an empty mesh are
reported, the meshes untouched; a 100k-face mesh reports progress and stops when cancelled,
unchanged. Prints "fcl_gpu_denoise: N checks passed" or exits non-zero.
"""

import os
import subprocess
import sys
import traceback

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
# FCL_ADDON_ZIP: the zip, installed and enabled as a user does (Preferences > Add-ons >
# Install); without it the add-on from the checkout.
ZIP = os.environ.get("FCL_ADDON_ZIP")
if not ZIP:
    sys.path.insert(0, os.path.join(REPO, "blender"))

argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
CLI = argv[0] if argv else os.path.join(REPO, "target", "release", "fcl-gpu")
OUT = argv[1] if len(argv) > 1 else "/tmp/fcl-blender-test"
os.makedirs(OUT, exist_ok=True)
checks = 0


def check(cond, what):
    global checks
    if not cond:
        raise AssertionError(what)
    checks += 1


def positions(obj):
    me = obj.data
    co = np.empty(len(me.vertices) * 3, dtype=np.float32)
    me.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def select_only(*objs):
    bpy.ops.object.select_all(action="DESELECT")
    for o in objs:
        o.select_set(True)
    if objs:
        bpy.context.view_layer.objects.active = objs[0]


def run_operator(**kw):
    """The operator as a script calls it, with an undo step as the menu makes one. Blender
    turns an ERROR report into a RuntimeError carrying the report's text (in the UI it is a
    report line)."""
    try:
        return bpy.ops.object.fcl_denoise("EXEC_DEFAULT", True, **kw), None
    except RuntimeError as e:
        return {"CANCELLED"}, str(e)


def main():
    global core
    if ZIP:
        bpy.ops.preferences.addon_install(filepath=ZIP, overwrite=True)
        bpy.ops.preferences.addon_enable(module="fcl_gpu_denoise")
        import fcl_gpu_denoise

        check(os.path.dirname(fcl_gpu_denoise.__file__) != os.path.join(REPO, "blender", "fcl_gpu_denoise"), "the installed copy")
    else:
        import fcl_gpu_denoise

        fcl_gpu_denoise.register()
    from fcl_gpu_denoise import core

    import fcl_gpu

    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    src = os.path.join(REPO, "assets", "cube-noisy.obj")
    # Blender's axes as the file's, so the positions are the file's numbers.
    bpy.ops.wm.obj_import(filepath=src, forward_axis="Y", up_axis="Z")
    cube = bpy.context.selected_objects[0]
    select_only(cube)
    me = cube.data
    noisy = positions(cube)
    check(len(me.vertices) == len(fcl_gpu.read(src).vertices), "the import keeps the file's vertices")

    # Things the denoise must leave alone.
    uv = me.uv_layers.new(name="test_uv")
    uv_values = np.random.default_rng(1).random(len(me.loops) * 2).astype(np.float32)
    uv.data.foreach_set("uv", uv_values)
    group = cube.vertex_groups.new(name="test_group")
    group.add(list(range(0, len(me.vertices), 3)), 0.25, "REPLACE")
    bpy.ops.ed.undo_push(message="before denoise")

    result, err = run_operator(backend="cpu")
    check(result == {"FINISHED"}, f"the operator finished: {result} {err}")
    got = positions(cube)
    out = os.path.join(OUT, "cube-denoised.obj")
    r = subprocess.run([CLI, "denoise", "--backend", "cpu", "--force", "-q", src, "-o", out], capture_output=True, text=True)
    check(r.returncode == 0, f"fcl-gpu denoise: {r.stderr}")
    want = fcl_gpu.read(out).vertices
    check(got.shape == want.shape and np.array_equal(got, want), "positions equal fcl-gpu denoise bit for bit")
    check(not np.array_equal(got, noisy), "the positions moved")
    after_uv = np.empty_like(uv_values)
    me.uv_layers["test_uv"].data.foreach_get("uv", after_uv)
    check(np.array_equal(after_uv, uv_values), "UVs kept")
    weights = [v.groups[0].weight if len(v.groups) else None for v in me.vertices]
    check(
        all((w == 0.25) if i % 3 == 0 else (w is None) for i, w in enumerate(weights)),
        "the vertex group kept",
    )
    bpy.ops.wm.obj_export(filepath=os.path.join(OUT, "exported.obj"), forward_axis="Y", up_axis="Z")
    check(os.path.getsize(os.path.join(OUT, "exported.obj")) > 0, "exported")

    # One undo step: back to the noisy positions.
    name = cube.name
    bpy.ops.ed.undo()
    cube = bpy.data.objects[name]
    check(np.array_equal(positions(cube), noisy), "undo restores the noisy positions")

    # A non-mesh selection: a report, nothing changed.
    empty = bpy.data.objects.new("an_empty", None)
    bpy.context.collection.objects.link(empty)
    select_only(empty)
    before = positions(cube)
    result, err = run_operator()
    check(result == {"CANCELLED"} and err and "no mesh with faces selected" in err, f"non-mesh: {err}")
    check(np.array_equal(positions(cube), before), "non-mesh: the cube untouched")
    select_only()
    result, err = run_operator()
    check(result == {"CANCELLED"} and err and "select a mesh object" in err, f"nothing selected: {err}")

    # An empty mesh (vertices, no faces): a report.
    flat = bpy.data.meshes.new("no_faces")
    flat.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [])
    flat_obj = bpy.data.objects.new("no_faces", flat)
    bpy.context.collection.objects.link(flat_obj)
    select_only(flat_obj)
    result, err = run_operator()
    check(result == {"CANCELLED"} and err and "no mesh with faces" in err, f"empty: {err}")

    # A 100k-face mesh: progress is reported, and a cancel leaves it as it was.
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=225, y_subdivisions=225, size=2.0)
    grid = bpy.context.active_object
    co = positions(grid)
    co[:, 2] += np.random.default_rng(2).normal(0.0, 0.002, len(co)).astype(np.float32)
    grid.data.vertices.foreach_set("co", co.ravel())
    grid.data.update()
    select_only(grid)
    grid.data.calc_loop_triangles()
    check(len(grid.data.loop_triangles) >= 100_000, f"{len(grid.data.loop_triangles)} faces")
    seen = []

    def listen(done, total):
        seen.append((done, total))
        if len(seen) == 2:
            core.cancel.set()

    core.listeners.append(listen)
    result, err = run_operator(backend="cpu")
    core.listeners.remove(listen)
    check(len(seen) >= 2, f"progress reported: {seen[:4]}")
    check(result == {"CANCELLED"} and err is None, f"cancelled: {result} {err}")
    check(np.array_equal(positions(grid), co), "cancelled: the mesh untouched")
    print(f"fcl_gpu_denoise: {checks} checks passed")


def run():
    """From the event loop, with the window as the context (what undo and the importers
    need), then quit."""
    code = 0
    try:
        window = bpy.context.window_manager.windows[0]
        with bpy.context.temp_override(window=window, screen=window.screen):
            main()
    except Exception:
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if bpy.app.background:
    print("run in a window (xvfb-run -a blender --factory-startup --python ...): undo needs one")
    sys.stdout.flush()
    os._exit(1)
bpy.app.timers.register(run, first_interval=0.5)
