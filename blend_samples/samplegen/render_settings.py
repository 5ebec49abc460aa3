"""Render settings shared by the samples: small, fast, and comparable between Eevee and Cycles."""
import bpy


def eevee_engine_name():
    """'BLENDER_EEVEE' on Blender 5.x (and 2.8-4.1); 'BLENDER_EEVEE_NEXT' on 4.2-4.4."""
    items = {e.identifier for e in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in items else "BLENDER_EEVEE"


def apply(scene, width=320, height=180, frame_end=48, cycles_samples=64):
    r = scene.render
    r.engine = eevee_engine_name()  # the add-on's target; Cycles is configured below as the reference
    r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
    r.fps = 24
    r.film_transparent = False
    r.filter_size = 1.0
    scene.frame_start, scene.frame_end = 1, frame_end
    # Standard, not AgX/Filmic: the PNGs then show the linear values through the plain sRGB curve.
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    c = scene.cycles
    c.device = "CPU"
    c.samples = cycles_samples
    c.use_denoising = False
    c.use_adaptive_sampling = False
    c.volume_biased = True  # ray marching: far less noise, ~0.5% darker than unbiased (docs/method.md s.4)
    c.volume_step_rate = 0.5
    c.max_bounces = 2
    c.transparent_max_bounces = 16
    c.pixel_filter_type = "BOX"
    c.filter_width = 1.0
    e = scene.eevee
    e.taa_render_samples = 16
    # The samples have no lights (self-lit surfaces, emitting volumes), but Eevee still renders virtual
    # shadow maps for the sun it extracts from the world: with software OpenGL that alone took over
    # 2 minutes for one 64x36 frame of the fog fly-through, against 4 s without.
    e.use_shadows = False
    if scene.world is not None:
        scene.world.use_sun_shadow = False
