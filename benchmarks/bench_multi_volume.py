"""Cost of several volumes (issue 6): one volume vs two separate vs two joined into one grid vs
the paper's translucent slices (B drawn as slices inside A's ray-volume).

    .venv/bin/python benchmarks/bench_multi_volume.py

Cloud A 96^3 (voxel 0.03), cloud B 64^3 (voxel 0.05, rotated, scaled) through it. Per case:
voxels built, time of a frame whose camera moved (reading + resampling, core, upload; the joint
grid is resampled only when a member changes, so a camera move costs core + upload only), the time
of a frame where a member moved (resampled again), and the peak memory the update allocates
(tracemalloc, numpy included). Cubic interpolation, no culling. For the slices also: their
count, the geometry update's share of the frame, the medium atlas and slice mesh sizes, and the
Eevee render time of one 160x90 frame for every case (the second render, shaders compiled).
"""
import os
import sys
import tempfile
import time
import tracemalloc

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon")]    # the add-on, and the tests' scenes.py

import bpy  # noqa: E402

import addon  # noqa: E402
import scenes as S  # noqa: E402
from addon.blender import names, scene_setup  # noqa: E402
from addon.blender import state  # noqa: E402


def _frame(scene, move):
    # The depsgraph handler rebuilds as soon as the move is evaluated: time the whole of it.
    tracemalloc.start()
    t = time.perf_counter()
    move()
    scene_setup.refresh(scene, bpy.context.evaluated_depsgraph_get())
    dt = time.perf_counter() - t
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return dt, peak


def case(tmp, label, with_b, method):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon.register()
    scene = bpy.context.scene
    a = S.write_vdb(os.path.join(tmp, "a.vdb"), {"density": S.ball(96, radius=0.45, soft=0.3)}, voxel_size=0.03)
    S.volume_object(a, name="A", material=S.fog_material("MA"))
    if with_b:
        b = S.write_vdb(os.path.join(tmp, "b.vdb"), {"density": S.ball(64, radius=0.45, soft=0.3)},
                        voxel_size=0.05)
        vb = S.volume_object(b, name="B", material=S.fog_material("MB"), location=(1.6, 0.9, 0.7))
        vb.rotation_euler, vb.scale = (0.4, 0.6, 0.9), (1.2, 0.8, 1.0)
    cam = S.camera((6.5, -3.0, 3.6), (2.0, 1.6, 1.5))
    scene.rayvolume.use_culling = False
    scene.rayvolume.overlap_method = method
    scene.render.resolution_x, scene.render.resolution_y = 160, 90
    bpy.ops.rayvolume.setup()
    s = scene.rayvolume
    rows = []
    for what, move in (("camera moved", lambda: setattr(cam, "location", (6.4, -3.1, 3.6))),
                       ("camera moved", lambda: setattr(cam, "location", (6.3, -3.2, 3.6))),
                       ("volume moved", lambda: setattr(bpy.data.objects["A"], "location", (0.01, 0, 0)))):
        dt, peak = _frame(scene, move)
        rows.append((label, what, s.voxels_built, s.time_read, s.time_core, s.time_upload, dt, peak))
        for guest, sl in ((vs.name, vs.slice_stats) for vs in state.of_scene(scene).volumes.values() if vs.slice_stats) if method == "SLICES" else ():
            print(f"{label}, {what}: host {scene_setup.hulls(scene)[0][names.SOURCE_KEY]}, {guest} as "
                  f"{sl['slices']} slices of spacing {sl['spacing']:.3f}, slice update "
                  f"{sl['slice_time'] * 1e3:.1f} ms (medium atlas upload included when the guest changed), medium atlas "
                  f"{sl['medium_bytes'] / 2 ** 20:.1f} MB, slice mesh {sl['mesh_bytes'] / 2 ** 20:.2f} MB")
    S.render_settings(scene, "BLENDER_EEVEE", width=160, height=90)
    path = os.path.join(tmp, "frame.exr")
    S.render_exr(scene, path)                       # compiles the shaders
    t = time.perf_counter()
    S.render_exr(scene, path)
    render_s[label] = time.perf_counter() - t
    addon.unregister()
    return rows


render_s = {}


def main():
    tmp = tempfile.mkdtemp(prefix="rv_bench_multi_")
    rows = case(tmp, "A alone", False, "JOINT")
    rows += case(tmp, "A + B separate", True, "SEPARATE")
    rows += case(tmp, "A + B joint", True, "JOINT")
    rows += case(tmp, "A + B slices", True, "SLICES")
    for label, _, vox, *_ in rows[::3]:
        print(f"{label}: {vox} voxels built per frame")
    print("\n| case | frame | voxels built | reading + resampling ms | core ms | upload ms | frame ms | peak MB |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for label, what, vox, tr, tc, tu, dt, peak in rows:
        print(f"| {label} | {what} | {vox} | {tr * 1e3:.0f} | {tc * 1e3:.0f} | {tu * 1e3:.0f} | "
              f"{dt * 1e3:.0f} | {peak / 2 ** 20:.0f} |")
    print("\nEevee render of one 160x90 frame (shaders compiled): " + ", ".join(
        f"{k} {v:.2f} s" for k, v in render_s.items()))


if __name__ == "__main__":
    main()
