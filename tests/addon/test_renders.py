"""Eevee + add-on against Cycles (the ground truth), and against Eevee's own volumetrics.

Cycles: CPU, biased volume ray marching at step rate 0.25, Standard view transform, linear EXR.
Scenes are tiny (160x90) and self-lit (emissive surfaces, no lights, no world), so the only
difference between the engines is how the volume is rendered. Eevee here is software OpenGL:
each new material costs seconds to tens of seconds of shader compilation, so the tests are few.
"""
import bpy
import numpy as np

import scenes as S
from addon.blender import handlers, state

MIN_PSNR = 38.0


def _compare(scene, tmp_path, label, setting=("CUBIC", 3)):
    S.render_settings(scene, "CYCLES", samples=64)
    ref = S.render_exr(scene, tmp_path / "cycles.exr")
    S.render_settings(scene, "BLENDER_EEVEE")
    own = S.render_exr(scene, tmp_path / "eevee_own.exr")
    if setting is None:     # the add-on's defaults
        setting = (scene.rayvolume.interpolation, scene.rayvolume.subgrid)
    scene.rayvolume.interpolation, scene.rayvolume.subgrid = setting
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    rv = S.render_exr(scene, tmp_path / "eevee_rayvolume.exr")
    p_own, p_rv = S.psnr(own, ref), S.psnr(rv, ref)
    # Quality = Auto, the default (issue 21's floors): within 1 dB of the fixed method above (cubic +
    # sub-grid 3, the best fixed one on these scenes, docs/quality.md) and 2 dB above Eevee's own.
    scene.rayvolume.quality = "AUTO"
    handlers.update_scene(scene, bpy.context.evaluated_depsgraph_get())
    choices = [v.choice for v in state.of_scene(scene).volumes.values()]
    assert choices and all(c is not None and not c.reason.startswith("custom") for c in choices)
    p_auto = S.psnr(S.render_exr(scene, tmp_path / "eevee_auto.exr"), ref)
    print(f"\n[{label}] PSNR vs Cycles: Eevee + rayvolume ({setting[0].lower()}, subgrid {setting[1]}) "
          f"{p_rv:.2f} dB, Auto ({'; '.join(c.reason for c in choices)}) {p_auto:.2f} dB, "
          f"Eevee volumetrics (defaults) {p_own:.2f} dB")
    assert p_rv >= MIN_PSNR
    assert p_rv > p_own
    assert p_auto >= p_rv - 1.0 and p_auto >= p_own + 2.0
    return ref, own


def test_eye_inside_fog_with_meshes_through_it(addon_on, tmp_path):
    """Ground fog, the camera standing in it, 'trees' (cylinders) and a floor through the fog."""
    n = (40, 40, 12)
    z = (np.arange(n[2]) + 0.5) / n[2]
    dens = np.broadcast_to(np.clip(1.2 - z, 0, 1)[None, None, :] * 0.8, n).copy()
    x = (np.arange(n[0]) + 0.5) / n[0]
    dens *= (0.6 + 0.4 * np.sin(7 * x))[:, None, None]
    path = S.write_vdb(tmp_path / "fog.vdb", {"density": dens}, voxel_size=0.25)
    S.volume_object(path, material=S.fog_material(density=0.6, emission=(0.5, 0.55, 0.6), strength=0.25))
    trunk = S.emissive_material("Trunk", (0.5, 0.3, 0.1))
    for i, (px, py) in enumerate([(3, 6), (6, 4), (5, 8), (7.5, 7), (2.5, 8.5)]):
        S.mesh_object("cylinder", f"Tree{i}", trunk, location=(px, py, 1.5), scale=(0.4, 0.4, 3))
    S.mesh_object("plane", "Floor", S.emissive_material("Floor", (0.15, 0.2, 0.1)),
                  location=(5, 5, 0.05), scale=(10, 10, 1))
    S.camera((4.5, 1.0, 1.0), (5.0, 6.0, 1.2), lens=24)
    _compare(bpy.context.scene, tmp_path, "eye inside fog")


def test_opaque_and_translucent_meshes_in_a_cloud(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "cloud.vdb", {"density": S.ball(32, radius=0.45, soft=0.25)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material(density=1.2, emission=(0.9, 0.8, 0.7), strength=0.8))
    S.mesh_object("cube", "Opaque", S.emissive_material("Opaque", (0.1, 0.6, 0.2)),
                  location=(1.2, 1.6, 1.6), rotation=(0.4, 0.2, 0.7), scale=(0.8, 0.8, 0.8))
    S.mesh_object("plane", "Glass", S.emissive_material("Glass", (0.2, 0.3, 0.9), alpha=0.5),
                  location=(1.8, 1.4, 1.6), rotation=(1.2, 0.1, 0.4), scale=(1.6, 1.6, 1))
    S.camera((5.5, -2.5, 3.0), (1.6, 1.6, 1.6))
    _compare(bpy.context.scene, tmp_path, "opaque + translucent in a cloud, default settings", setting=None)


def test_orthographic_view(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "cloud.vdb", {"density": S.ball(24, radius=0.45, soft=0.3)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material(density=3.0, emission=(0.7, 0.7, 0.9), strength=1.0))
    S.mesh_object("plane", "Card", S.emissive_material("Card", (0.8, 0.2, 0.1)),
                  location=(1.2, 1.2, 1.2), rotation=(0.7, 0.0, 0.3), scale=(1.5, 1.5, 1))
    S.camera((6.0, -4.0, 5.0), (1.2, 1.2, 1.2), ortho_scale=3.5)
    scene = bpy.context.scene
    ref, own = _compare(scene, tmp_path, "orthographic")
    # Cycles still renders the original volume while the add-on is set up (Material Output
    # targets; the hull is transparent to Cycles) ...
    S.render_settings(scene, "CYCLES", samples=64)
    p_cycles = S.psnr(S.render_exr(scene, tmp_path / "cycles_with_addon.exr"), ref)
    # ... and after remove() Eevee renders exactly what it rendered before setup.
    bpy.ops.rayvolume.remove()
    S.render_settings(scene, "BLENDER_EEVEE")
    p_eevee = S.psnr(S.render_exr(scene, tmp_path / "eevee_after_remove.exr"), own)
    print(f"[orthographic] Cycles with the add-on set up vs before: {p_cycles:.1f} dB; "
          f"Eevee after remove() vs before setup: {p_eevee:.1f} dB")
    assert p_cycles >= 50.0
    assert p_eevee >= 60.0


def test_animation_camera_flies_into_the_volume(addon_on, tmp_path):
    """bpy.ops.render.render(animation=True) in background mode: the handlers rebuild per frame."""
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "cloud.vdb", {"density": S.ball(32, radius=0.48, soft=0.3)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material(density=1.5, emission=(0.8, 0.7, 0.6), strength=0.8))
    S.mesh_object("cube", "Core", S.emissive_material("Core", (0.9, 0.3, 0.1)),
                  location=(1.6, 1.6, 1.6), scale=(0.5, 0.5, 0.5))
    cam = S.camera((5.0, -3.0, 2.5), (1.6, 1.6, 1.6))
    for f, loc in ((1, (5.0, -3.0, 2.5)), (2, (3.4, -0.8, 2.1)), (3, (2.3, 0.7, 1.8))):
        cam.location = loc
        S.look_at(cam, (1.6, 1.6, 1.6))
        cam.keyframe_insert("location", frame=f)
        cam.keyframe_insert("rotation_euler", frame=f)
    scene.frame_start, scene.frame_end = 1, 3
    refs = []
    S.render_settings(scene, "CYCLES", samples=64)
    for f in (1, 2, 3):
        scene.frame_set(f)
        refs.append(S.render_exr(scene, tmp_path / f"cycles_{f}.exr"))
    scene.frame_set(1)
    scene.rayvolume.interpolation, scene.rayvolume.subgrid = "CUBIC", 3
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    S.render_settings(scene, "BLENDER_EEVEE")
    scene.render.filepath = str(tmp_path / "anim_")
    bpy.ops.render.render(animation=True)
    for f, ref in zip((1, 2, 3), refs):
        img = S.read_exr(str(tmp_path / f"anim_{f:04d}.exr"))
        p = S.psnr(img, ref)
        # The wrong frame's ray-volume would be far off: check each frame against the others too.
        others = [S.psnr(img, r) for g, r in zip((1, 2, 3), refs) if g != f]
        print(f"\n[animation] frame {f}: {p:.2f} dB vs its Cycles frame (vs other frames: "
              + ", ".join(f"{o:.1f}" for o in others) + ")")
        assert p >= MIN_PSNR
        assert all(p > o + 3 for o in others)


def test_far_from_origin_renders_like_at_origin(addon_on, tmp_path):
    """Everything moved by 10^5 units: double-precision camera maths on the CPU, and the hull
    samples through an exact per-vertex index attribute instead of the GPU's world position.
    The same materials are moved (not rebuilt), so Eevee compiles its shaders once."""
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "cloud.vdb", {"density": S.ball(32, radius=0.45, soft=0.25)}, voxel_size=0.1)
    fog = S.volume_object(path, material=S.fog_material(density=1.2, emission=(0.9, 0.8, 0.7), strength=0.8))
    cube = S.mesh_object("cube", "Opaque", S.emissive_material("Opaque", (0.1, 0.6, 0.2)),
                         location=(1.2, 1.6, 1.6), rotation=(0.4, 0.2, 0.7), scale=(0.8, 0.8, 0.8))
    cam = S.camera((5.5, -2.5, 3.0), (1.6, 1.6, 1.6))
    scene.rayvolume.interpolation, scene.rayvolume.subgrid = "CUBIC", 3
    S.render_settings(scene, "BLENDER_EEVEE")
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    at_origin = S.render_exr(scene, tmp_path / "origin.exr")
    for o in (fog, cube, cam):
        o.location = tuple(c + 1e5 for c in o.location)
    bpy.context.view_layer.update()       # the depsgraph handler rebuilds for the moved scene
    far = S.render_exr(scene, tmp_path / "far.exr")
    p = S.psnr(far, at_origin)
    # The same frame with the mesh sampling through the GPU's world position (no per-mesh map).
    from addon.blender.shading import mesh_index
    assert all(k in cube for k in mesh_index.keys(state.identity(fog)))
    scene.rayvolume.enabled = False     # keep the handlers from writing the map back
    mesh_index.clear([cube])
    cube.update_tag()
    p_world = S.psnr(S.render_exr(scene, tmp_path / "far_world.exr"), at_origin)
    print(f"\n[far from origin] 10^5 units away vs at the origin: {p:.2f} dB "
          f"(meshes through the world position instead of their own double-precision map: {p_world:.2f} dB)")
    # Measured 51.21 against 51.17 dB: the rest of the gap is Eevee's own single-precision
    # rasterisation at 10^5 units, so this only guards against a regression of the mesh path.
    assert p >= 45.0 and p >= p_world - 0.5


def test_baked_sequence_renders_without_the_addon(empty_blend, tmp_path):
    """After bake, the saved .blend renders the same frames with the add-on not even registered."""
    import addon
    addon.register()
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "cloud.vdb", {"density": S.ball(24, radius=0.45, soft=0.25)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material(density=1.5, emission=(0.9, 0.8, 0.7), strength=0.8))
    cam = S.camera((5.0, -3.0, 2.5), (1.2, 1.2, 1.2))
    for f, loc in ((1, (5.0, -3.0, 2.5)), (2, (3.0, -1.0, 2.0))):
        cam.location = loc
        S.look_at(cam, (1.2, 1.2, 1.2))
        cam.keyframe_insert("location", frame=f)
        cam.keyframe_insert("rotation_euler", frame=f)
    scene.frame_set(1)
    S.render_settings(scene, "BLENDER_EEVEE")
    bpy.ops.rayvolume.setup()
    scene.frame_set(2)
    live = S.render_exr(scene, tmp_path / "live_2.exr")
    assert bpy.ops.rayvolume.bake(frame_start=1, frame_end=2, directory=str(tmp_path / "bake")) == {"FINISHED"}
    blend = str(tmp_path / "baked.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    addon.unregister()
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    scene.frame_set(2)
    baked = S.render_exr(scene, tmp_path / "baked_2.exr")
    scene.frame_set(1)
    baked_1 = S.render_exr(scene, tmp_path / "baked_1.exr")
    p, p_other = S.psnr(baked, live), S.psnr(baked_1, live)
    print(f"\n[bake] reopened .blend without the add-on, frame 2 vs the live render: {p:.1f} dB "
          f"(its frame 1: {p_other:.1f} dB)")
    assert p >= 50.0 and p_other < 30.0
