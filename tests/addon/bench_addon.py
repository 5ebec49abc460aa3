"""Per-frame cost outside the core, 128^3 volume (a benchmark script, not a test).

    .venv/bin/python tests/addon/bench_addon.py

Prints, per frame of a 2-file VDB sequence with a moving camera: reading (grids + material
evaluation), core (linear build, no culling), upload (atlas packing + image + node values), and
the cost of an unchanged frame. Floor (issue 3): reading + upload <= core linear; unchanged < 5 ms.
"""
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.dirname(os.path.dirname(HERE)), HERE]

import bpy  # noqa: E402

import addon  # noqa: E402
import scenes as S  # noqa: E402
from addon.blender import handlers  # noqa: E402


def main():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon.register()
    tmp = tempfile.mkdtemp(prefix="rv_bench_")
    for f, r in ((1, 0.42), (2, 0.45)):
        S.write_vdb(os.path.join(tmp, f"fog_{f:04d}.vdb"), {"density": S.ball(126, radius=r, soft=0.3)},
                    voxel_size=0.02)
    fog = S.volume_object(os.path.join(tmp, "fog_0001.vdb"), material=S.fog_material())
    fog.data.is_sequence, fog.data.frame_start, fog.data.frame_duration = True, 1, 2
    cam = S.camera((4, -3, 2), (1.3, 1.3, 1.3))
    cam.keyframe_insert("location", frame=1)
    cam.location = (3.5, -2.5, 2)
    cam.keyframe_insert("location", frame=2)
    scene = bpy.context.scene
    scene.rayvolume.use_culling = False
    scene.rayvolume.interpolation = "LINEAR"   # the floor compares with the core's linear build
    scene.frame_set(1)
    bpy.ops.rayvolume.setup()
    s = scene.rayvolume
    for f in (2, 1, 2):
        scene.frame_set(f)
        outside = s.time_read + s.time_upload
        print(f"frame {f}: reading {s.time_read * 1e3:6.1f} ms  core {s.time_core * 1e3:6.1f} ms  "
              f"upload {s.time_upload * 1e3:6.1f} ms  -> outside core {outside / max(s.time_core, 1e-9):.2f}x core "
              f"({s.voxels_built} voxels)")
    t = time.perf_counter()
    handlers.update_scene(scene, bpy.context.evaluated_depsgraph_get())
    print(f"unchanged frame: {(time.perf_counter() - t) * 1e3:.2f} ms")
    addon.unregister()


if __name__ == "__main__":
    main()
