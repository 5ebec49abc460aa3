"""Per-frame cost outside the core, 128^3 volume (a benchmark script, not a test).

    .venv/bin/python benchmarks/bench_addon.py [rounds]

A 2-file VDB sequence (126^3 balls, box about 116^3 voxels) with a moving camera. Per build it
prints reading (grids + material evaluation), core (linear build, no culling), upload (atlas
packing + image + node values) and the whole frame's wall time; then camera-only moves (the
material evaluation is reused: outside the core there is only the upload), and an unchanged
frame. Floor (issue 3): reading + upload <= core linear, an unchanged frame < 5 ms. Timings on
a shared machine are noisy: the summary takes the minimum ratio and the median per kind.
"""
import os
import statistics
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests", "addon")]    # the add-on, and the tests' scenes.py

import bpy  # noqa: E402

import addon  # noqa: E402
import scenes as S  # noqa: E402
from addon.blender import handlers  # noqa: E402


def _row(label, s, wall):
    outside = s.time_read + s.time_upload
    ratio = outside / max(s.time_core, 1e-9)
    print(f"{label:<14} reading {s.time_read * 1e3:6.1f} ms  core {s.time_core * 1e3:6.1f} ms  "
          f"upload {s.time_upload * 1e3:6.1f} ms  -> outside core {ratio:.2f}x core  "
          f"(frame {wall * 1e3:6.1f} ms, {s.voxels_built} voxels)")
    return ratio, s.time_read, s.time_core, s.time_upload


def _summary(kind, rows):
    r = list(zip(*rows))
    print(f"{kind:<12} min ratio {min(r[0]):.2f}x, median {statistics.median(r[0]):.2f}x  "
          f"(median reading {statistics.median(r[1]) * 1e3:.1f} ms, core {statistics.median(r[2]) * 1e3:.1f} ms, "
          f"upload {statistics.median(r[3]) * 1e3:.1f} ms; {len(rows)} builds)")


def main(rounds=4):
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
    scene.frame_set(2)      # the first read of a file is slower (disk cache): not counted
    frames, moves = [], []
    for _ in range(rounds):
        for f in (1, 2):
            t = time.perf_counter()
            scene.frame_set(f)
            frames.append(_row(f"frame {f}:", s, time.perf_counter() - t))
    cam.animation_data_clear()      # camera-only moves: same grids, same material
    depsgraph = bpy.context.evaluated_depsgraph_get()
    for i in range(2 * rounds):
        t = time.perf_counter()
        cam.location.x += 0.05
        bpy.context.view_layer.update()     # the depsgraph handler rebuilds (as in the viewport)
        handlers.update_scene(scene, depsgraph)
        moves.append(_row(f"camera move {i + 1}:", s, time.perf_counter() - t))
    unchanged = []
    for _ in range(5):
        t = time.perf_counter()
        handlers.update_scene(scene, depsgraph)
        unchanged.append(time.perf_counter() - t)
    _summary("new frame:", frames)
    _summary("camera move:", moves)
    print(f"unchanged frame: {min(unchanged) * 1e3:.2f} ms (median {statistics.median(unchanged) * 1e3:.2f} ms)")
    addon.unregister()


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 4)
