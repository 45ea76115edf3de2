"""The README's Blender pictures: a real scan in the viewport before and after the add-on's
operator, and the window with the operator's redo panel.

    xvfb-run -a -s "-screen 0 1280x800x24" blender --factory-startup \\
        --python blender/screenshots.py -- SCAN.obj OUT_DIR

Uses the add-on from the checkout (fill its vendor/ folder first: scripts/blender-addon dev
does). Writes OUT_DIR/blender-before.png, blender-after.png and blender-panel.png.
"""

import os
import sys
import traceback

import bpy

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "blender"))
argv = sys.argv[sys.argv.index("--") + 1 :]
SCAN, OUT = argv[0], argv[1]


def view3d(window):
    for area in window.screen.areas:
        if area.type == "VIEW_3D":
            region = next(r for r in area.regions if r.type == "WINDOW")
            return area, region
    raise RuntimeError("no 3D view")


def shoot(name, window, area=None):
    path = os.path.join(OUT, name)
    if area is None:
        with bpy.context.temp_override(window=window, screen=window.screen):
            bpy.ops.screen.screenshot(filepath=path)
    else:
        with bpy.context.temp_override(window=window, screen=window.screen, area=area):
            bpy.ops.screen.screenshot_area(filepath=path)
    print("wrote", path)


def step(state):
    """One stage per timer call, so the window redraws between them."""
    window = bpy.context.window_manager.windows[0]
    area, region = view3d(window)
    ctx = dict(window=window, screen=window.screen, area=area, region=region)
    stage = state["stage"]
    wm = bpy.context.window_manager
    if stage == 0:
        # A fresh window closes the splash screen.
        with bpy.context.temp_override(**ctx):
            bpy.ops.wm.read_factory_settings()
    elif stage == 1:
        import fcl_gpu_denoise

        fcl_gpu_denoise.register()
        with bpy.context.temp_override(**ctx):
            for o in list(bpy.data.objects):
                bpy.data.objects.remove(o)
            bpy.ops.wm.obj_import(filepath=SCAN)
            obj = bpy.context.selected_objects[0]
            bpy.context.view_layer.objects.active = obj
            space = area.spaces.active
            space.shading.type = "SOLID"
            space.overlay.show_floor = False
            space.overlay.show_axis_x = False
            space.overlay.show_axis_y = False
            space.overlay.show_outline_selected = False
    elif stage == 2:
        with bpy.context.temp_override(**ctx):
            bpy.ops.view3d.view_axis(type="FRONT")
            bpy.ops.view3d.view_selected()
    elif stage == 3:
        shoot("blender-before.png", window, area)
    elif stage == 4:
        with bpy.context.temp_override(**ctx):
            bpy.ops.object.fcl_denoise("INVOKE_DEFAULT", True)
    elif stage == 5:
        done = wm.operators and wm.operators[-1].bl_idname == "OBJECT_OT_fcl_denoise"
        if not done and state.get("waits", 0) < 1200:
            state["waits"] = state.get("waits", 0) + 1
            return 0.5
    elif stage == 6:
        shoot("blender-after.png", window, area)
    elif stage == 7:
        # The redo panel as a popup (the corner panel is folded after a menu run).
        with bpy.context.temp_override(**ctx):
            bpy.ops.screen.redo_last("INVOKE_DEFAULT")
    elif stage == 8:
        shoot("blender-panel.png", window)
    else:
        os._exit(0)
    state["stage"] = stage + 1
    return 1.0


def timer(state={"stage": 0}):
    try:
        return step(state)
    except Exception:
        traceback.print_exc()
        os._exit(1)


os.makedirs(OUT, exist_ok=True)
bpy.app.timers.register(timer, first_interval=1.0, persistent=True)
