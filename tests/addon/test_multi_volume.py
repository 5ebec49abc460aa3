"""Several volumes in one scene (issue 6): interpenetrating, separate along one line of sight,
small dense inside large thin; a volume far outside the view; remove() with several volumes.

Renders against Cycles as tests/test_renders.py does (CPU, biased volume mode, step rate 0.25,
linear EXR, 128x72, self-lit surfaces, no world). Each render test prints Eevee + rayvolume with
the add-on's defaults (joint ray-volume for overlapping volumes) and Eevee's own volumetrics; the
interpenetrating pair also with separate ray-volumes (overlap_method SEPARATE, what the add-on did
before issue 6). Materials are shared between tests where possible
(software OpenGL compiles every new shader for tens of seconds).
"""
import time

import bpy
import numpy as np

import scenes as S
from addon.blender import names, scene_setup, volume_update

MIN_PSNR = 38.0
W, H = 128, 72


def _render_all(scene, tmp_path, label, methods=("JOINT", "SEPARATE")):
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
    p = r["psnr"]
    assert p["JOINT"] >= MIN_PSNR
    assert p["JOINT"] > p["eevee_own"]
    assert p["JOINT"] > p["SEPARATE"]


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
    calls = volume_update.core_calls
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert bpy.data.objects.get(names.per_volume("hull", "CloudFar")) is not None      # it is set up ...
    assert volume_update.core_calls - calls == 2                                        # ... and not built
    assert scene.rayvolume.voxels_built < scene.rayvolume.voxels_total
    three = S.render_exr(scene, tmp_path / "three.exr")
    p_far = S.psnr(three, two)
    print(f"[far volume] image with a third volume out of view vs without: {p_far:.1f} dB; "
          f"core builds for the three volumes: {volume_update.core_calls - calls}")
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
    r = _render_all(scene, tmp_path, "small dense volume inside a large thin one", methods=("JOINT",))
    assert r["JOINT_groups"] == 1
    p = r["psnr"]
    assert p["JOINT"] >= MIN_PSNR
    assert p["JOINT"] > p["eevee_own"]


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
