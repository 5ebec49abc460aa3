"""Settings: scene.rayvolume (PropertyGroup), with per-volume overrides on object.rayvolume."""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty, PointerProperty

INTERPOLATIONS = [("LINEAR", "Linear", "Linear interpolation on the previous shell (fast)"),
                  ("CUBIC", "Cubic", "Cubic interpolation with a limiter (less light diffusion)")]


SCALE_HELP = ("Voxels per axis of the ray-volume, relative to the grid: below 1 a coarser build (0.5 builds "
              "1/8 of the voxels); 2 or 3 a finer one, for volumes whose voxels cover several pixels")


def _subgrid_ok(self, context):
    # The core accepts 1 or 3 only; snap 2 to 3 rather than fail later in a handler.
    if self.subgrid == 2:
        self.subgrid = 3


class RV_PG_volume_settings(bpy.types.PropertyGroup):
    """Ray-volume settings of one Volume object"""
    use_override: BoolProperty(name="Override Scene Settings", default=False,
                               description="Use this volume's own interpolation, sub-grid and resolution scale "
                                           "instead of the scene's")
    enabled: BoolProperty(name="Use Ray-Volume", default=True,
                          description="Build a ray-volume for this Volume object")
    interpolation: EnumProperty(name="Interpolation", items=INTERPOLATIONS, default="CUBIC",
                                description="How each shell of the wavefront reads the one before it")
    subgrid: IntProperty(name="Sub-grid", min=1, max=3, default=1, update=_subgrid_ok,
                         description="1, or 3 for the paper's 3x denser shell lattice (slower, most accurate)")
    resolution_scale: FloatProperty(name="Resolution Scale", min=0.1, max=4.0, soft_min=0.25, soft_max=3.0,
                                    default=1.0, description=SCALE_HELP)
    use_lighting: BoolProperty(name="Lit by Scene Lights", default=True,
                               description="Single scattering from the scene's lights and world, and the "
                                           "dominant sun's shadow on meshes (blender/lights_update.py)")


class RV_PG_scene_settings(bpy.types.PropertyGroup):
    """Ray-volume settings of the scene"""
    enabled: BoolProperty(name="Per-Frame Updates", default=True,
                          description="Rebuild the ray-volumes when the camera, frame or material changes")
    is_setup: BoolProperty(name="Set Up", default=False, options={"HIDDEN"},
                           description="Set Up has run in this scene (Remove clears it)")
    # Default cubic: on oblique views plain linear blurs light enough to lose to Eevee's own
    # volumetrics (36.2 vs 37.9 dB on the cloud test scene; cubic 46.8 dB, cubic + sub-grid 58.6 dB).
    interpolation: EnumProperty(name="Interpolation", items=INTERPOLATIONS, default="CUBIC",
                                description="How each shell of the wavefront reads the one before it")
    subgrid: IntProperty(name="Sub-grid", min=1, max=3, default=1, update=_subgrid_ok,
                         description="1, or 3 for the paper's 3x denser shell lattice (slower, most accurate)")
    resolution_scale: FloatProperty(
        name="Resolution Scale", min=0.1, max=4.0, soft_min=0.25, soft_max=3.0, default=1.0,
        description=SCALE_HELP)
    use_culling: BoolProperty(name="Cull to View", default=True,
                              description="Build only the part of the volume inside the camera's view")
    # Slices by default: measured against Cycles they beat the joint ray-volume on both overlap test
    # scenes (46.5 / 52.0 dB against 43.5 / 48.1) at a twentieth of its frame time; the joint grid
    # is what a bake needs (docs/overlap.md).
    overlap_method: EnumProperty(name="Overlapping Volumes", default="SLICES",
                                 description="How volumes whose boxes overlap are drawn together (Set Up again "
                                             "after changing it)", items=[
        ("JOINT", "Joint Ray-Volume", "Volumes whose boxes overlap are resampled into one grid and built once"),
        ("SEPARATE", "Separate", "Each volume keeps its own ray-volume; overlapping ones ignore each other"),
        ("SLICES", "Translucent Slices", "The paper's scheme: the largest volume of a group keeps its ray-volume, "
                                         "the others are drawn inside it as view-aligned translucent slices")])
    slice_spacing: FloatProperty(name="Slice Spacing", min=0.05, max=8.0, default=0.5,
                                 description="Translucent Slices: view-depth spacing of the slices, in the "
                                             "volume's smallest voxel size")
    threads: IntProperty(name="Threads", min=0, default=0, description="0 = all cores")
    # 0: automatic, sized from the machine the file is opened on (logic/memory.py, docs/memory.md).
    memory_budget: IntProperty(name="Memory Budget (MiB)", min=0, default=0, subtype="NONE",
                               description="Largest estimated memory one volume's grid, ray-volume and atlas may "
                                           "take; a volume over it is refused with a report before anything "
                                           "is allocated. 0: a quarter of this machine's physical memory")
    cache_directory: StringProperty(name="Bake Folder", subtype="DIR_PATH", default="//rayvolume_bake/",
                                    description="Where Bake writes the ray-volume images (relative to the .blend)")
    # Last build, shown in the panel (seconds).
    time_read: FloatProperty(name="Reading", default=0.0, options={"SKIP_SAVE"},
                             description="Last build: reading the grids and evaluating the material (s)")
    time_core: FloatProperty(name="Core", default=0.0, options={"SKIP_SAVE"},
                             description="Last build: the ray-volume itself (s)")
    time_upload: FloatProperty(name="Upload", default=0.0, options={"SKIP_SAVE"},
                               description="Last build: writing the images and node values (s)")
    voxels_built: IntProperty(name="Voxels Built", default=0, options={"SKIP_SAVE"},
                              description="Last build: voxels the core computed (the part in view)")
    voxels_total: IntProperty(name="Voxels Total", default=0, options={"SKIP_SAVE"},
                              description="Last build: voxels of the set-up volumes")
    compare_psnr: FloatProperty(name="PSNR vs Cycles", default=0.0, options={"SKIP_SAVE"},
                                description="Last Compare with Cycles result (dB); 0: not run")


CLASSES = (RV_PG_volume_settings, RV_PG_scene_settings)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.rayvolume = PointerProperty(type=RV_PG_scene_settings)
    bpy.types.Object.rayvolume = PointerProperty(type=RV_PG_volume_settings)


def unregister():
    del bpy.types.Object.rayvolume
    del bpy.types.Scene.rayvolume
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)


def effective(scene, obj):
    """(interpolation 'linear'|'cubic', subgrid, enabled) for one volume."""
    s = scene.rayvolume
    o = obj.rayvolume
    src = o if o.use_override else s
    return src.interpolation.lower(), (3 if src.subgrid >= 2 else 1), o.enabled


def effective_scale(scene, obj):
    """Resolution scale for one volume (its override, else the scene's)."""
    o = obj.rayvolume
    return round(float((o if o.use_override else scene.rayvolume).resolution_scale), 4)


def memory_budget(scene):
    """The scene's memory budget in bytes (logic/memory.py: 0 is automatic)."""
    from ..logic import memory
    return memory.budget_bytes(scene.rayvolume.memory_budget)
