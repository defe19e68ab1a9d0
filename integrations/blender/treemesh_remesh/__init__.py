"""Remesh with treemesh: a Blender add-on that turns the selected mesh (or a point-cloud
object: vertices without faces) into an artist mesh with the installed `treemesh` command.

The command runs in a child process; a modal timer polls it, so Blender keeps responding,
shows its progress in the status bar, and Esc cancels it. The result becomes a new object
beside the original, named with the settings that made it (and holding them, with the
model's SHA-256, as custom properties). Run from a script or `blender -b`, the operator waits
for the command instead (there is no event loop to poll from).
"""
import time

import bpy
import mathutils

from . import job as _job

bl_info = {
    "name": "Remesh with treemesh",
    "author": "treemesh",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > treemesh",
    "description": "Generate an artist mesh from the selected object or point cloud with treemesh (TreeMeshGPT)",
    "category": "Mesh",
}


class TreeMeshPreferences(bpy.types.AddonPreferences):
    bl_idname = __name__
    cli: bpy.props.StringProperty(name="treemesh command", subtype="FILE_PATH", default="",
                                  description="the treemesh executable (empty: $TREEMESH_CLI, else treemesh on PATH)")

    def draw(self, context):
        self.layout.prop(self, "cli")


class TreeMeshSettings(bpy.types.PropertyGroup):
    model: bpy.props.StringProperty(name="Model", subtype="FILE_PATH", default="",
                                    description="weights (.tmw, .safetensors, .pt, 7bit, 9bit); empty: the bundled model")
    seed: bpy.props.IntProperty(name="Seed", default=0, min=0)
    samples: bpy.props.IntProperty(name="Best of", default=1, min=1, max=16,
                                   description="decode this many seeds together and keep the one nearest the input")
    temperature: bpy.props.FloatProperty(name="Temperature", default=0.0, min=0.0, max=4.0,
                                         description="one temperature at every step (0: treemesh's schedule)")
    top_k: bpy.props.IntProperty(name="Top-k", default=10, min=0, max=130, description="0: all")
    max_faces: bpy.props.IntProperty(name="Max faces", default=0, min=0, description="0: no limit")
    up: bpy.props.EnumProperty(name="Up axis", default="z", description="the object's up axis (Blender is Z-up)",
                               items=[("z", "Z", "Z up (Blender's own)"), ("y", "Y", "Y up (most OBJ and glTF files, imported as they are)")])


def world_geometry(context, obj):
    """(vertices in world coordinates, triangles) of obj with its modifiers applied; no
    triangles for a point-cloud object (vertices only)."""
    evaluated = obj.evaluated_get(context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        m = obj.matrix_world
        vertices = [tuple(m @ v.co) for v in mesh.vertices]
        triangles = [tuple(t.vertices) for t in mesh.loop_triangles]
    finally:
        evaluated.to_mesh_clear()
    return vertices, triangles


def add_result(context, source, vertices, faces, info, settings):
    """The generated mesh as a new object beside `source` (to its +X side), named and tagged
    with what made it."""
    label = f"seed {info.get('seed', settings.seed)}"
    if settings.samples > 1:
        label += f" best-of {settings.samples}"
    if settings.temperature > 0:
        label += f" t {settings.temperature:g}"
    name = f"{source.name} treemesh {label}"
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(vertices, [], faces)
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    corners = [source.matrix_world @ mathutils.Vector(c) for c in source.bound_box]
    width = max(c.x for c in corners) - min(c.x for c in corners)
    obj.location.x += 1.2 * width if width > 0 else 1.0
    for key, value in (("treemesh_model", info.get("model", "")), ("treemesh_model_sha256", info.get("model_sha256", "")),
                       ("treemesh_seed", int(info.get("seed", settings.seed))), ("treemesh_best_of", settings.samples),
                       ("treemesh_temperature", settings.temperature), ("treemesh_top_k", settings.top_k),
                       ("treemesh_up", settings.up), ("treemesh_stop_reason", info.get("stop_reason", "")),
                       ("treemesh_source", source.name)):
        obj[key] = value
    (source.users_collection[0] if source.users_collection else context.scene.collection).objects.link(obj)
    return obj


class OBJECT_OT_treemesh_remesh(bpy.types.Operator):
    """Generate an artist mesh from the active object with treemesh, beside it"""
    bl_idname = "object.treemesh_remesh"
    bl_label = "Remesh with treemesh"
    bl_options = {"REGISTER", "UNDO"}

    _job = None
    _timer = None

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "MESH" and len(obj.data.vertices) > 0

    def _start(self, context):
        settings = context.scene.treemesh
        prefs = context.preferences.addons[__name__].preferences if __name__ in context.preferences.addons else None
        self._source = context.active_object
        vertices, triangles = world_geometry(context, self._source)
        self._job = _job.GenerateJob(vertices, triangles, cli=prefs.cli if prefs else "",
                                     model=bpy.path.abspath(settings.model) if settings.model else "",
                                     seed=settings.seed, samples=settings.samples, temperature=settings.temperature,
                                     top_k=settings.top_k, max_faces=settings.max_faces, up=settings.up)

    def _finish(self, context):
        settings = context.scene.treemesh
        try:
            vertices, faces, info = self._job.result()
        finally:
            self._job.close()
        obj = add_result(context, self._source, vertices, faces, info, settings)
        self.report({"INFO"}, f"treemesh: {obj.name}: {len(faces)} faces ({info.get('stop_reason', '')})")
        return obj

    def execute(self, context):  # scripts and `blender -b`: wait for the command
        try:
            self._start(context)
            while self._job.poll() is None:
                time.sleep(0.1)
            self._finish(context)
        except (RuntimeError, ValueError, OSError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}

    def invoke(self, context, event):  # the UI: poll from a timer, Esc cancels
        try:
            self._start(context)
        except (RuntimeError, ValueError, OSError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.25, window=context.window)
        wm.modal_handler_add(self)
        context.workspace.status_text_set("treemesh: starting (Esc to cancel)")
        return {"RUNNING_MODAL"}

    def _end_modal(self, context):
        context.window_manager.event_timer_remove(self._timer)
        context.workspace.status_text_set(None)

    def modal(self, context, event):
        if event.type == "ESC":
            self._job.close()
            self._end_modal(context)
            self.report({"WARNING"}, "treemesh: cancelled")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if self._job.poll() is None:
            context.workspace.status_text_set(f"treemesh: {self._job.progress} (Esc to cancel)")
            return {"PASS_THROUGH"}
        self._end_modal(context)
        try:
            self._finish(context)
        except (RuntimeError, ValueError, OSError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}


class VIEW3D_PT_treemesh(bpy.types.Panel):
    bl_label = "Remesh with treemesh"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "treemesh"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.treemesh
        for name in ("model", "seed", "samples", "temperature", "top_k", "max_faces"):
            layout.prop(settings, name)
        layout.row().prop(settings, "up", expand=True)
        layout.operator(OBJECT_OT_treemesh_remesh.bl_idname, icon="MOD_REMESH")


CLASSES = (TreeMeshPreferences, TreeMeshSettings, OBJECT_OT_treemesh_remesh, VIEW3D_PT_treemesh)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.treemesh = bpy.props.PointerProperty(type=TreeMeshSettings)


def unregister():
    del bpy.types.Scene.treemesh
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
