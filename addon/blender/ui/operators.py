"""Operators: Setup, Remove, Bake. Problems are reported naming the object, never raised."""
import bpy
from bpy.props import EnumProperty, IntProperty, StringProperty

from .. import bake, scene_setup


def _report_all(op, reports):
    for level, msg in reports:
        op.report({level}, msg)


class RAYVOLUME_OT_setup(bpy.types.Operator):
    """Build ray-volumes for the visible Volume objects and composite them in Eevee"""
    bl_idname = "rayvolume.setup"
    bl_label = "Set Up Ray-Volumes"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        bake.unbake(context.scene)    # after a bake: live again (the baked files stay on disk)
        try:
            reports = scene_setup.setup(context.scene, context.evaluated_depsgraph_get())
        except Exception as e:  # noqa: BLE001 (per-volume problems are caught inside; this is a defect)
            self.report({"ERROR"}, scene_setup.failure(context.scene.name, e))
            return {"CANCELLED"}
        if not context.scene.rayvolume.is_setup:
            _report_all(self, reports)
            return {"CANCELLED"}
        # Some volumes were set up: per-object problems are warnings, not a failed operator.
        _report_all(self, [("WARNING" if lvl == "ERROR" else lvl, m) for lvl, m in reports])
        s = context.scene.rayvolume
        self.report({"INFO"}, f"ray-volumes set up: {s.voxels_built} of {s.voxels_total} voxels built")
        return {"FINISHED"}


class RAYVOLUME_OT_remove(bpy.types.Operator):
    """Remove everything the add-on created and restore the materials"""
    bl_idname = "rayvolume.remove"
    bl_label = "Remove Ray-Volumes"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        bake.unbake(context.scene)    # per-frame updates back as they were before a bake
        scene_setup.remove(context.scene)
        return {"FINISHED"}


class RAYVOLUME_OT_bake(bpy.types.Operator):
    """Write the ray-volume images of a frame range as EXR and switch to the baked sequence"""
    bl_idname = "rayvolume.bake"
    bl_label = "Bake Ray-Volumes"
    bl_options = {"REGISTER"}

    frame_start: IntProperty(name="Start", default=-1, description="-1: the scene's start")
    frame_end: IntProperty(name="End", default=-1, description="-1: the scene's end")
    directory: StringProperty(name="Folder", subtype="DIR_PATH", default="",
                              description="Empty: the scene's Bake Folder")
    step: EnumProperty(name="Step", default="ALL", description="What this run of Bake does (render farms split it)",
                       items=[
            ("ALL", "Write and Switch", "Write the range's files, then switch the scene to them"),
            ("WRITE", "Write Only", "Write the range's files only (a render farm's chunk; docs/farms.md)"),
            ("SWITCH", "Switch Only", "Switch the scene to the range's files, already written (all must be there)")])

    def execute(self, context):
        scene = context.scene
        start = scene.frame_start if self.frame_start < 0 else self.frame_start
        end = scene.frame_end if self.frame_end < 0 else self.frame_end
        if end < start:
            self.report({"ERROR"}, f"bake: frame_end {end} is before frame_start {start}")
            return {"CANCELLED"}
        try:
            folder = bake.resolve_folder(self.directory or scene.rayvolume.cache_directory)
        except bake.BakeError as e:
            self.report({"ERROR"}, f"bake failed: {e}")
            return {"CANCELLED"}
        if not scene.rayvolume.is_setup:
            reports = scene_setup.setup(scene, context.evaluated_depsgraph_get())
            _report_all(self, reports)
            if not scene.rayvolume.is_setup:
                return {"CANCELLED"}
        sliced = bake.sliced_volumes(scene)
        if sliced:
            # Slices follow the camera every frame, so a file without Python could not replay them:
            # the overlapping volumes are set up again as one joint ray-volume, which bakes.
            bake.unbake(scene)
            scene.rayvolume.overlap_method = "JOINT"
            reports = scene_setup.setup(scene, context.evaluated_depsgraph_get())
            _report_all(self, reports)
            self.report({"WARNING"}, f"bake: {', '.join(sliced)} drawn as translucent slices, which follow the "
                                     "camera and cannot be baked; set up again as a joint ray-volume "
                                     "(Overlapping Volumes: Joint Ray-Volume) for the bake")
        try:
            written = 0
            if self.step in {"ALL", "WRITE"}:
                written = bake.write(context, start, end, folder)
            if self.step in {"ALL", "SWITCH"}:
                bake.switch(context, start, end, folder)
        except (OSError, RuntimeError, bake.BakeError) as e:
            self.report({"ERROR"}, f"bake failed: {e}")
            return {"CANCELLED"}
        if self.step in {"ALL", "SWITCH"} and not bpy.data.filepath:
            self.report({"WARNING"}, "bake: the file is not saved, so the baked images have absolute paths, which "
                                     "render farms do not copy (docs/farms.md); save the file and bake again for a farm")
        if self.step == "SWITCH":
            self.report({"INFO"}, f"switched to the baked frames {start}-{end} in {folder}")
        else:
            self.report({"INFO"}, f"baked {written} images to {folder}")
        return {"FINISHED"}


CLASSES = (RAYVOLUME_OT_setup, RAYVOLUME_OT_remove, RAYVOLUME_OT_bake)


# classes registered in order, unregistered in reverse
register, unregister = bpy.utils.register_classes_factory(CLASSES)
