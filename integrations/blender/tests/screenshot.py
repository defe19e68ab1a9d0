"""The docs' picture of the panel (docs/blender_panel.png): Blender with a window (under Xvfb),
the add-on enabled, Suzanne remeshed through the modal operator (INVOKE_DEFAULT, as the
button runs it), a screenshot while it runs (the status bar shows its progress) and one when
the result is in. Blender 3.4 cannot pick a sidebar tab from Python, so the "treemesh" tab is
clicked from outside (xdotool). How it was run:

    blender -b --factory-startup --python-expr "import bpy; bpy.ops.wm.save_as_mainfile(filepath='/tmp/start.blend')"
    Xvfb :77 -screen 0 1400x850x24 &
    DISPLAY=:77 TREEMESH_CLI=build/apps/treemesh blender /tmp/start.blend --python integrations/blender/tests/screenshot.py &
    sleep 8; DISPLAY=:77 xdotool mousemove 1143 255 click 1   # the sidebar's "treemesh" tab

(a .blend on the command line keeps the splash screen away). SHOT_DIR: where the PNGs go.
"""
import os
import sys
import time
import traceback

import addon_utils
import bpy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
addon_utils.enable("treemesh_remesh", default_set=False, handle_error=None)
OUT = os.environ.get("SHOT_DIR", "/tmp")
state = {"t0": time.time(), "phase": 0, "mid": False}


def view3d():
    for window in bpy.context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                return window, area, [r for r in area.regions if r.type == "WINDOW"][0]
    return None, None, None


def shot(window, name):
    with bpy.context.temp_override(window=window):
        bpy.ops.screen.screenshot(filepath=os.path.join(OUT, name))


def step():
    window, area, region = view3d()
    if area is None:
        return 0.5
    if state["phase"] == 0:
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        bpy.ops.mesh.primitive_monkey_add()
        bpy.context.active_object.name = "Suzanne"
        s = bpy.context.scene.treemesh
        s.seed, s.samples, s.max_faces = 3, 2, 400
        area.spaces[0].show_region_ui = True
        with bpy.context.temp_override(window=window, area=area, region=region):
            bpy.ops.view3d.view_all()
            print("INVOKE", bpy.ops.object.treemesh_remesh("INVOKE_DEFAULT"), flush=True)
        state["phase"] = 1
        return 1.0
    if state["phase"] == 1:
        if not state["mid"] and time.time() - state["t0"] > 12:
            state["mid"] = True
            shot(window, "blender-running.png")
        if any("treemesh" in o.name for o in bpy.data.objects):
            state["phase"] = 2
            with bpy.context.temp_override(window=window, area=area, region=region):
                bpy.ops.view3d.view_all()
            return 1.0
        if time.time() - state["t0"] > 90:
            raise TimeoutError("no result in 90 s")
        return 0.5
    shot(window, "blender-result.png")
    print("DONE", [(o.name, len(o.data.polygons)) for o in bpy.data.objects], flush=True)
    bpy.ops.wm.quit_blender()


def guarded():
    try:
        return step()
    except Exception:
        traceback.print_exc()
        bpy.ops.wm.quit_blender()


bpy.app.timers.register(guarded, first_interval=2.0)
