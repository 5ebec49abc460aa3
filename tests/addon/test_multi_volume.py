"""Several volumes in one scene (issue 6): interpenetrating, separate along one line of sight,
small dense inside large thin; a volume far outside the view; remove() with several volumes.

Renders against Cycles as tests/test_renders.py does (CPU, biased volume mode, step rate 0.25,
linear EXR, 128x72, self-lit surfaces, no world). Each render test prints, side by side on the
same frame, Eevee + rayvolume with the joint ray-volume (JOINT), with the paper's translucent
slices (SLICES: the larger volume keeps its ray-volume, the other is drawn as slices in it) and
Eevee's own volumetrics; the interpenetrating pair also with separate ray-volumes (SEPARATE, what
the add-on did before issue 6). Materials are shared between tests where possible
(software OpenGL compiles every new shader for tens of seconds).
"""
import os
import time

import bpy
import numpy as np
import pytest

import scenes as S
from addon.blender import names, scene_setup
from addon.blender.build import volume_slices
from addon.blender import state

MIN_PSNR = 38.0
W, H = 128, 72


def _slice_objects(scene):
    return [o for o in scene.objects if volume_slices.GUEST_KEY in o]


def _render_all(scene, tmp_path, label, methods=("JOINT", "SEPARATE", "SLICES")):
    """-> {name: image}; prints PSNR vs Cycles for every method and Eevee's own volumetrics."""
    t = [time.perf_counter()]
    S.render_settings(scene, "CYCLES", samples=64, width=W, height=H)
    ref = S.render_exr(scene, tmp_path / "cycles.exr")
    t.append(time.perf_counter())
    S.render_settings(scene, "BLENDER_EEVEE", width=W, height=H)
    out = {"cycles": ref, "eevee_own": S.render_exr(scene, tmp_path / "eevee_own.exr")}
    t.append(time.perf_counter())
    for method in methods:
        scene.rayvolume.overlap_method = method
        assert bpy.ops.rayvolume.setup() == {"FINISHED"}
        out[method] = S.render_exr(scene, tmp_path / f"eevee_{method.lower()}.exr")
        out[method + "_groups"] = len(scene_setup.hulls(scene))
        out[method + "_slices"] = [(o[volume_slices.HOST_KEY], o[volume_slices.GUEST_KEY]) for o in _slice_objects(scene)]
        bpy.ops.rayvolume.remove()
        t.append(time.perf_counter())
    print("\nrender seconds (cycles, eevee own, " + ", ".join(methods).lower() + "): "
          + ", ".join(f"{b - a:.0f}" for a, b in zip(t, t[1:])))
    figures = {k: S.psnr(v, ref) for k, v in out.items() if isinstance(v, np.ndarray) and k != "cycles"}
    print(f"\n[{label}] PSNR vs Cycles: " + ", ".join(
        f"{'Eevee volumetrics (defaults)' if k == 'eevee_own' else 'Eevee + rayvolume ' + k.lower()} {v:.2f} dB"
        for k, v in figures.items()))
    out["psnr"] = figures
    return out


def two_interpenetrating(tmp_path):
    """A cloud and a rotated, non-uniformly scaled coarser one through it, a card through both."""
    a = S.write_vdb(tmp_path / "a.vdb", {"density": S.ball(32, radius=0.45, soft=0.25)}, voxel_size=0.1)
    b = S.write_vdb(tmp_path / "b.vdb", {"density": S.ball(20, radius=0.45, soft=0.3)}, voxel_size=0.13)
    S.volume_object(a, name="CloudA", material=S.fog_material("MatA", density=1.2, emission=(0.9, 0.8, 0.7),
                                                                 strength=0.8))
    vb = S.volume_object(b, name="CloudB", material=S.fog_material("MatB", density=2.0,
                                                                      emission=(0.3, 0.5, 0.9), strength=1.0),
                         location=(1.7, 0.9, 0.8))
    vb.rotation_euler = (0.4, 0.6, 0.9)
    vb.scale = (1.3, 0.8, 1.0)
    S.mesh_object("plane", "Card", S.emissive_material("Card", (0.8, 0.2, 0.1)),
                  location=(2.4, 1.9, 1.7), rotation=(1.1, 0.2, 0.5), scale=(2.2, 1.4, 1))
    S.camera((6.5, -3.0, 3.6), (2.2, 1.8, 1.7))


def test_two_interpenetrating_volumes_with_a_mesh_through_both(addon_on, tmp_path):
    two_interpenetrating(tmp_path)
    scene = bpy.context.scene
    r = _render_all(scene, tmp_path, "two interpenetrating volumes + card")
    assert r["JOINT_groups"] == 1 and r["SEPARATE_groups"] == 2
    assert r["SLICES_groups"] == 1 and r["SLICES_slices"] == [("CloudA", "CloudB")]   # A the larger box
    assert r["JOINT_slices"] == r["SEPARATE_slices"] == []
    p = r["psnr"]
    for method in ("JOINT", "SLICES"):
        assert p[method] >= MIN_PSNR
        assert p[method] > p["eevee_own"]
    # Separate ray-volumes now composite both volumes on the card (one composite each, chained),
    # which brought them from 40.2 to 45.2 dB, past the joint grid's resampling (43.7 dB); the
    # slices still beat them (46.8 dB), the hulls' object order being what separate gets wrong.
    assert p["SLICES"] > p["SEPARATE"]


def test_two_separate_volumes_along_one_line_of_sight(addon_on, tmp_path):
    """Near cloud A in front of far cloud B, a cube inside B seen through A. A's object origin
    lies beyond B (its grid starts 80 voxels from it): Eevee sorts blended hulls by their
    origins, so only hulls centred on their boxes composite far to near here."""
    scene = bpy.context.scene
    a = S.write_vdb(tmp_path / "a.vdb", {"density": S.ball(24, radius=0.45, soft=0.25)}, voxel_size=0.1,
                    ijk=(0, -80, 0))
    b = S.write_vdb(tmp_path / "b.vdb", {"density": S.ball(20, radius=0.45, soft=0.3)}, voxel_size=0.13)
    S.volume_object(a, name="CloudA", material=S.fog_material("MatA", density=1.2, emission=(0.9, 0.8, 0.7),
                                                                 strength=0.8), location=(0.0, 8.0, 0.0))
    S.volume_object(b, name="CloudB", material=S.fog_material("MatB", density=2.0, emission=(0.3, 0.5, 0.9),
                                                                 strength=1.0), location=(0.3, 3.2, 0.0))
    S.mesh_object("cube", "Core", S.emissive_material("Card", (0.8, 0.2, 0.1)),
                  location=(1.6, 4.5, 1.3), rotation=(0.3, 0.4, 0.2), scale=(0.6, 0.6, 0.6))
    S.camera((1.9, -4.5, 1.8), (1.3, 4.0, 1.2), lens=40)
    r = _render_all(scene, tmp_path, "two separate volumes, one behind the other", methods=("JOINT",))
    assert r["JOINT_groups"] == 2           # separate volumes stay separate
    p = r["psnr"]
    assert p["JOINT"] >= MIN_PSNR
    assert p["JOINT"] > p["eevee_own"]

    # A third volume far outside the view (behind the camera) changes nothing and builds nothing.
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    S.render_settings(scene, "BLENDER_EEVEE", width=W, height=H)
    two = S.render_exr(scene, tmp_path / "two.exr")
    c = S.write_vdb(tmp_path / "c.vdb", {"density": S.ball(24, radius=0.45, soft=0.25)}, voxel_size=0.1)
    S.volume_object(c, name="CloudFar", material=bpy.data.materials["MatA"], location=(1.0, -40.0, 0.0))
    calls = state.of_scene(bpy.context.scene).core_calls
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert bpy.data.objects.get(names.per_volume("hull", "CloudFar")) is not None      # it is set up ...
    assert state.of_scene(bpy.context.scene).core_calls - calls == 2                                        # ... and not built
    assert scene.rayvolume.voxels_built < scene.rayvolume.voxels_total
    three = S.render_exr(scene, tmp_path / "three.exr")
    p_far = S.psnr(three, two)
    print(f"[far volume] image with a third volume out of view vs without: {p_far:.1f} dB; "
          f"core builds for the three volumes: {state.of_scene(bpy.context.scene).core_calls - calls}")
    assert p_far >= 60.0


def test_small_dense_volume_inside_a_large_thin_one(addon_on, tmp_path):
    scene = bpy.context.scene
    big = S.write_vdb(tmp_path / "big.vdb", {"density": S.ball(40, radius=0.5, soft=0.5)}, voxel_size=0.15)
    small = S.write_vdb(tmp_path / "small.vdb", {"density": S.ball(16, radius=0.45, soft=0.2)}, voxel_size=0.05)
    S.volume_object(big, name="CloudA", material=S.fog_material("MatA", density=0.3, emission=(0.5, 0.6, 0.7),
                                                                   strength=0.3))
    S.volume_object(small, name="CloudB", material=S.fog_material("MatB", density=6.0, emission=(1.0, 0.6, 0.2),
                                                                     strength=4.0), location=(2.7, 2.5, 2.6))
    S.camera((9.0, -5.0, 5.0), (2.9, 2.9, 2.9), lens=45)
    r = _render_all(scene, tmp_path, "small dense volume inside a large thin one", methods=("JOINT", "SLICES"))
    assert r["JOINT_groups"] == 1
    assert r["SLICES_groups"] == 1 and r["SLICES_slices"] == [("CloudA", "CloudB")]   # the small one sliced
    p = r["psnr"]
    for method in ("JOINT", "SLICES"):
        assert p[method] >= MIN_PSNR
        assert p[method] > p["eevee_own"]


def test_remove_restores_everything_with_several_volumes(addon_on, tmp_path):
    from test_setup_remove import scene_snapshot
    scene = bpy.context.scene
    two_interpenetrating(tmp_path)
    c = S.write_vdb(tmp_path / "c.vdb", {"density": S.ball(12)}, voxel_size=0.1)
    S.volume_object(c, name="CloudC", material=S.fog_material("MatC"), location=(-4.0, 0.0, 0.0))
    S.mesh_object("cube", "InC", S.emissive_material("InC", (0.1, 0.8, 0.1)), location=(-3.4, 0.6, 0.6),
                  scale=(0.3, 0.3, 0.3))
    before = scene_snapshot()
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    hulls = sorted(h.name for h in scene_setup.hulls(scene))
    assert hulls == ["RV_hull_CloudA", "RV_hull_CloudC"]          # A+B joint, C alone
    for name in ("CloudA", "CloudB", "CloudC"):                   # every volume hidden from Eevee
        assert names.WRAP_KEY in bpy.data.objects[name].data.materials[0]
    assert bpy.data.materials["Card"].node_tree.nodes[names.PREFIX + "composite"].node_tree.name \
        == "RV_composite_CloudA"
    assert bpy.data.materials["InC"].node_tree.nodes[names.PREFIX + "composite"].node_tree.name \
        == "RV_composite_CloudC"
    once = scene_snapshot()
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert scene_snapshot() == once                                # idempotent
    scene.frame_set(2)                                             # per-frame path on a joint group
    bpy.ops.rayvolume.remove()
    assert scene_snapshot() == before


def test_bake_with_slices_bakes_the_joint_ray_volume(addon_on, tmp_path):
    """Slices cannot be baked (they follow the camera): Bake sets the group up again as one joint
    ray-volume, says so, and bakes that."""
    scene = bpy.context.scene
    two_interpenetrating(tmp_path)
    scene.rayvolume.overlap_method = "SLICES"
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert _slice_objects(scene)
    assert bpy.ops.rayvolume.bake(frame_start=1, frame_end=1, directory=str(tmp_path / "bake")) == {"FINISHED"}
    assert scene.rayvolume.overlap_method == "JOINT" and _slice_objects(scene) == []
    assert [h.name for h in scene_setup.hulls(scene)] == ["RV_hull_CloudA"]
    assert any(f.endswith(".exr") and "CloudA" in f for f in os.listdir(tmp_path / "bake"))
    bpy.ops.rayvolume.remove()


def test_slices_follow_the_camera_switch_methods_and_remove(addon_on, tmp_path):
    """SLICES without rendering: the slices are made at Set Up and only rewritten per frame (no
    datablock created in a handler), follow the camera, are hidden from Cycles renders, refuse to
    bake; Set Up again with another method leaves no stale parts; remove() restores the scene."""
    from test_setup_remove import scene_snapshot
    scene = bpy.context.scene
    two_interpenetrating(tmp_path)
    cam = scene.camera
    cam.keyframe_insert("location", frame=1)
    cam.location = (5.5, -4.0, 4.2)
    cam.keyframe_insert("location", frame=2)
    scene.frame_set(1)
    before = scene_snapshot()
    scene.rayvolume.overlap_method = "SLICES"
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert [h.name for h in scene_setup.hulls(scene)] == ["RV_hull_CloudA"]
    sl = bpy.data.objects["RV_slices_CloudB"]
    assert bpy.data.materials["Card"].node_tree.nodes[names.PREFIX + "composite"].node_tree.name \
        == "RV_composite_CloudA"
    for name in ("CloudA", "CloudB"):                      # Eevee's volumetrics skip both
        assert names.WRAP_KEY in bpy.data.objects[name].data.materials[0]
    co1 = np.empty(len(sl.data.vertices) * 3, np.float32)
    sl.data.vertices.foreach_get("co", co1)
    counts = {k: len(getattr(bpy.data, k)) for k in ("objects", "meshes", "materials", "images", "node_groups")}
    n0 = state.of_scene(bpy.context.scene).slice_updates
    scene.frame_set(2)                                     # the camera moved: new slices
    assert state.of_scene(bpy.context.scene).slice_updates == n0 + 1
    co2 = np.empty_like(co1)
    sl.data.vertices.foreach_get("co", co2)
    assert not np.allclose(co1, co2)
    assert {k: len(getattr(bpy.data, k)) for k in counts} == counts
    # the slices stand on planes facing the camera, inside B's box
    st = state.of_volume(bpy.context.scene, bpy.data.objects["CloudB"]).slice_stats
    assert 20 <= st["slices"] <= 200
    fwd = -np.array(cam.matrix_world.col[2][:3])
    pts = (co2.reshape(-1, 3) + np.array(sl.matrix_world.translation))[: 12 * st["slices"]].reshape(st["slices"], 12, 3)
    depth = pts @ fwd
    assert np.allclose(depth, depth[:, :1], atol=1e-4) and np.all(np.diff(depth[:, 0]) < 0)   # far first
    # Cycles renders the volumes themselves: the render_pre handler hides the slices from it.
    from addon.blender import handlers
    scene.render.engine = "CYCLES"
    handlers.on_render_pre(scene)
    assert sl.hide_render
    S.render_settings(scene, "BLENDER_EEVEE")
    handlers.on_render_pre(scene)
    assert not sl.hide_render
    from addon.blender import bake
    with pytest.raises(bake.BakeError, match="CloudB: drawn as translucent slices.*cannot be baked"):
        bake.bake(bpy.context, 1, 1, str(tmp_path / "bake"))        # the operator switches to joint first
    # Set Up again with the other methods: no slices left over, the card follows the composite.
    scene.rayvolume.overlap_method = "SEPARATE"
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert sorted(h.name for h in scene_setup.hulls(scene)) == ["RV_hull_CloudA", "RV_hull_CloudB"]
    assert _slice_objects(scene) == [] and bpy.data.images.get("RV_medium_CloudB") is None
    scene.rayvolume.overlap_method = "JOINT"
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert [h.name for h in scene_setup.hulls(scene)] == ["RV_hull_CloudA"]
    assert bpy.data.objects.get("RV_hull_CloudB") is None
    scene.rayvolume.overlap_method = "SLICES"
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    once = scene_snapshot()
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert scene_snapshot() == once                        # idempotent
    assert bpy.data.materials["Card"].node_tree.nodes[names.PREFIX + "composite"].node_tree.name \
        == "RV_composite_CloudA"
    bpy.ops.rayvolume.remove()
    assert scene_snapshot() == before
