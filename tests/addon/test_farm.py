"""Render farms (issue 23, docs/farms.md): chunked bakes, tools/farm.py's steps and their exit codes,
farm-safe baked files (blender-asset-tracer), and the Flamenco job type.

Each step runs as its own process (the bpy module opening the .blend, as `blender -b` would), so the
chunks share nothing but the bake folder, as on separate machines.
"""
import glob
import json
import os
import shutil
import subprocess
import sys

import bpy
import numpy as np
import pytest

import scenes as S
from addon.blender import names

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FARM = os.path.join(REPO, "tools", "farm.py")
FRAMES = 6


BAT_VENV = os.path.join(REPO, "build", "batvenv")     # build/: ignored, `make clean` removes it


def _bat():
    """blender-asset-tracer's `bat` (BAT 1.23, with zstandard: Blender 5 saves zstd-compressed files):
    $RV_BAT, PATH, or a scratch venv under build/ made here once with pip (it is not a dependency of
    the add-on, so it stays out of .venv). None when none can be had (no network)."""
    def works(c):
        return c and os.path.isfile(c) and subprocess.run([c, "version"], capture_output=True).returncode == 0
    for c in (os.environ.get("RV_BAT"), shutil.which("bat"), os.path.join(BAT_VENV, "bin", "bat")):
        if works(c):
            return c
    try:
        subprocess.run([sys.executable, "-m", "venv", "--clear", BAT_VENV], check=True, capture_output=True,
                       timeout=300)
        subprocess.run([os.path.join(BAT_VENV, "bin", "python"), "-m", "pip", "install", "-q",
                        "blender-asset-tracer==1.23", "zstandard"], check=True, capture_output=True, timeout=600)
    except (subprocess.SubprocessError, OSError):
        return None
    c = os.path.join(BAT_VENV, "bin", "bat")
    return c if works(c) else None


def farm(*args, blend=None, cwd=None):
    """tools/farm.py in a fresh process, as `python tools/farm.py STEP ... --blend FILE`."""
    cmd = [sys.executable, FARM, *map(str, args)] + (["--blend", str(blend)] if blend else [])
    return subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=600)


def farm_in_blender(blend, *args):
    """As `blender -b FILE --python-exit-code 1 --python tools/farm.py -- STEP ...`: the file is open
    before the script runs and the script reads its arguments after '--'."""
    code = ("import sys, bpy, runpy; bpy.ops.wm.open_mainfile(filepath=sys.argv[1]); "
            "sys.argv = ['blender', '-b', sys.argv[1], '--python', sys.argv[2], '--'] + sys.argv[3:]; "
            "runpy.run_path(sys.argv[4], run_name='__main__')")
    return subprocess.run([sys.executable, "-c", code, str(blend), FARM, *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def _principled(name):
    m, nt, out = S.new_material(name)
    pv = nt.nodes.new("ShaderNodeVolumePrincipled")
    pv.inputs["Density"].default_value = 2.0
    nt.links.new(pv.outputs[0], out.inputs["Volume"])
    return m


def make_project(root, render_size=None):
    """root/scene.blend, set up: a 6-frame VDB sequence (relative paths) and a static volume lit by a
    sun (in-scattering and the volume shadow atlas), a camera moving every frame."""
    os.makedirs(root / "vdb")
    for f in range(1, FRAMES + 1):
        S.write_vdb(root / "vdb" / f"fog_{f:04d}.vdb", {"density": S.ball(10, radius=0.25 + 0.03 * f)},
                    voxel_size=0.1)
    S.write_vdb(root / "vdb" / "lit.vdb", {"density": S.ball(8, radius=0.4)}, voxel_size=0.1)
    bpy.ops.wm.save_as_mainfile(filepath=str(root / "scene.blend"))   # saved first: relative paths
    fog = S.volume_object("//vdb/fog_0001.vdb", material=S.fog_material())
    fog.data.is_sequence = True
    fog.data.frame_start, fog.data.frame_duration = 1, FRAMES
    S.volume_object("//vdb/lit.vdb", name="Lit", material=_principled("LitMat"), location=(1.5, 0, 0))
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.rotation_euler = (0.6, 0.2, 0.3)
    bpy.context.scene.collection.objects.link(sun)
    cam = S.camera((3, -3, 2), (0.9, 0.5, 0.5))
    for f in range(1, FRAMES + 1):
        cam.location = (3 - 0.3 * f, -3 + 0.4 * f, 2)
        cam.keyframe_insert("location", frame=f)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, FRAMES
    scene.rayvolume.overlap_method = "SEPARATE"
    if render_size:
        S.render_settings(scene, "BLENDER_EEVEE", *render_size)
    scene.frame_set(1)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert {h[names.SOURCE_KEY] for h in __import__("addon.blender.scene_setup", fromlist=["x"]).hulls(scene)} \
        == {"Fog", "Lit"}
    bpy.ops.wm.save_mainfile()
    return root / "scene.blend"


def _files(folder):
    return sorted(os.path.basename(f) for f in glob.glob(os.path.join(folder, "*")))


def test_three_chunks_equal_one_bake_and_check_finds_gaps(addon_on, tmp_path):
    blend = make_project(tmp_path / "proj")
    bake_dir = tmp_path / "proj" / "rayvolume_bake"
    for a, b in ((1, 2), (5, 6)):
        r = farm("bake", a, b, blend=blend)
        assert r.returncode == 0, r.stderr[-2000:]
    # Only those ranges were written; check names the first missing frame and exits 1.
    assert {f.split("_")[-1][:4] for f in _files(bake_dir)} == {"0001", "0002", "0005", "0006"}
    r = farm("check", 1, FRAMES, blend=blend)
    assert r.returncode == 1
    assert r.stderr.strip().splitlines()[-1] == (
        f"rayvolume farm: check failed: incomplete bake in {bake_dir}: frame 3: not baked "
        "(RV_bake_0003.json missing) (and 1 more)")
    r = farm_in_blender(blend, "bake", 3, 4)         # the middle chunk, the Blender way
    assert r.returncode == 0, r.stderr[-2000:]
    r = farm("check", 1, FRAMES, blend=blend)
    assert r.returncode == 0, r.stderr
    chunked = _files(bake_dir)
    # Per frame: both volumes' atlases, the lit one's shadow atlas, one record.
    assert len(chunked) == FRAMES * 4 and "RV_shadow_Lit_0003.exr" in chunked, chunked
    # One bake of the whole range, in this process (its caches warm from Set Up), into another folder.
    full = tmp_path / "full"
    assert bpy.ops.rayvolume.bake(frame_start=1, frame_end=FRAMES, directory=str(full)) == {"FINISHED"}
    assert _files(full) == chunked
    for name in chunked:
        assert (full / name).read_bytes() == (bake_dir / name).read_bytes(), name
    # The atlases do change from frame to frame (the comparison is not of six copies).
    a1, a4 = (S.read_exr(str(bake_dir / f"RV_atlas_Fog_000{f}.exr")) for f in (1, 4))
    assert a1.shape != a4.shape or not np.array_equal(a1, a4)

    # switch: the saved file now renders from the sequences: relative SEQUENCE images only, no
    # absolute path anywhere, per-frame updates off.
    r = farm("switch", 1, FRAMES, blend=blend)
    assert r.returncode == 0, r.stderr
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    ours = [i for i in bpy.data.images if names.tagged(i)]
    assert sorted(i.name for i in ours) == ["RV_atlas_Fog", "RV_atlas_Lit", "RV_shadow_Lit"]
    for img in ours:
        assert img.source == "SEQUENCE" and img.filepath.startswith("//rayvolume_bake/"), img.filepath
    for db in list(bpy.data.images) + list(bpy.data.volumes) + list(bpy.data.libraries):
        assert not os.path.isabs(db.filepath) or db.filepath.startswith("//"), db.filepath
    assert not scene.rayvolume.enabled
    for idb in list(bpy.data.objects) + list(bpy.data.scenes) + list(bpy.data.node_groups):
        for k in idb.keys():
            v = str(idb[k])
            assert str(tmp_path) not in v, (idb.name, k, v)     # no dependency hidden in a property
    bat = _bat()
    if bat is None:
        pytest.skip("blender-asset-tracer could not be installed (pip install blender-asset-tracer zstandard)")
    r = subprocess.run([bat, "list", str(blend)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    listed = {os.path.basename(line.strip()) for line in r.stdout.splitlines() if line.strip()}
    needed = {f for f in chunked if f.endswith(".exr")} | {f"fog_{f:04d}.vdb" for f in range(1, FRAMES + 1)} \
        | {"lit.vdb"}
    assert needed <= listed, sorted(needed - listed)


def test_farm_steps_exit_nonzero_with_the_frame_and_reason(addon_on, tmp_path):
    blend = make_project(tmp_path / "proj")
    os.remove(tmp_path / "proj" / "vdb" / "fog_0004.vdb")
    r = farm_in_blender(blend, "bake", 3, 5)
    assert r.returncode == 1
    last = r.stderr.strip().splitlines()[-1]
    assert last == "rayvolume farm: bake failed: bake failed: frame 4: Fog: fog_0004.vdb not found", last
    # frame 3 was good and stays; nothing of frames 4 and 5 is left as if it were baked.
    left = _files(tmp_path / "proj" / "rayvolume_bake")
    assert left == ["RV_atlas_Fog_0003.exr", "RV_atlas_Lit_0003.exr", "RV_bake_0003.json", "RV_shadow_Lit_0003.exr"]
    assert farm("check", 3, 5, blend=blend).returncode == 1
    # An unwritable folder (a file is in the way).
    (tmp_path / "blocker").write_text("")
    r = farm("bake", 1, 1, "--folder", tmp_path / "blocker" / "bake", blend=blend)
    assert r.returncode == 1
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("rayvolume farm: bake failed: bake failed: cannot write into the bake folder "
                           f"{tmp_path / 'blocker' / 'bake'}: "), last
    # switch over frames not all baked refuses and saves nothing.
    mtime = os.path.getmtime(blend)
    r = farm("switch", 3, 5, blend=blend)
    assert r.returncode == 1 and "frame 4: not baked" in r.stderr.strip().splitlines()[-1]
    assert os.path.getmtime(blend) == mtime


def test_bat_packed_copy_renders_on_two_workers_as_the_original(addon_on, tmp_path):
    """The floor of issue 23: a BAT-packed copy of the baked scene, in another folder, rendered by two
    worker processes over disjoint frames without the add-on, equals one process rendering the original."""
    bat = _bat()
    if bat is None:
        pytest.skip("blender-asset-tracer could not be installed (pip install blender-asset-tracer zstandard)")
    blend = make_project(tmp_path / "proj", render_size=(80, 45))
    assert farm("bake", 1, FRAMES, blend=blend).returncode == 0
    r = farm("switch", 1, FRAMES, blend=blend)
    assert r.returncode == 0, r.stderr
    packed = tmp_path / "farm_storage" / "job"
    r = subprocess.run([bat, "pack", str(blend), str(packed)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert len(glob.glob(str(packed / "rayvolume_bake" / "*.exr"))) == FRAMES * 3
    r = farm("render", 2, 4, "--output", "//render/f_####", blend=blend)
    assert r.returncode == 0, r.stderr[-2000:]
    # The original is moved away while the workers render: the copy must hold everything itself.
    os.rename(tmp_path / "proj", tmp_path / "proj_away")
    for a, b in ((2, 3), (4, 4)):      # farm.py's render step registers no add-on
        r = farm("render", a, b, "--output", "//render/f_####", blend=packed / "scene.blend")
        assert r.returncode == 0, r.stderr[-2000:]
    for f in (2, 3, 4):
        orig = S.read_exr(str(tmp_path / "proj_away" / "render" / f"f_{f:04d}.exr"))
        copy = S.read_exr(str(packed / "render" / f"f_{f:04d}.exr"))
        assert np.array_equal(orig, copy), (f, float(np.abs(orig - copy).max()))
        # The fog is there (a missing image would render magenta or nothing).
        assert orig.max() > 0.05 and not np.any((orig[..., 0] > 0.9) & (orig[..., 2] > 0.9) & (orig[..., 1] < 0.1))
    f2, f4 = (S.read_exr(str(packed / "render" / f"f_{f:04d}.exr")) for f in (2, 4))
    assert not np.array_equal(f2, f4)


# -- the Flamenco job type's tasks, run as a worker would run them ----------------------------------
FAKE_BLENDER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fake_blender.py")


def compile_flamenco_job(tmp_path, settings):
    node = shutil.which("node") or shutil.which("nodejs")
    if node is None:
        pytest.skip("node is not installed: the Flamenco job type cannot be compiled here")
    s = tmp_path / "flamenco_settings.json"
    s.write_text(json.dumps(settings))
    r = subprocess.run([node, os.path.join(REPO, "tests", "logic", "flamenco_harness.js"),
                        os.path.join(REPO, "tools", "flamenco", "rayvolume.js"), str(s)],
                       capture_output=True, text=True, timeout=60, check=True)
    return json.loads(r.stdout)["tasks"]


def run_task(task):
    """A Flamenco worker's blender-render command: {exe} {exeArgs} {argsBefore} {blendfile} {args},
    Blender being tests/addon/fake_blender.py; workers of the rayvolume-bake type have the add-on."""
    env = dict(os.environ, RV_ADDON="1" if task["type"] == "rayvolume-bake" else "0")
    for cmd in task["commands"]:
        assert cmd["name"] == "blender-render", cmd
        p = cmd["parameters"]
        assert (p["exe"], p["exeArgs"]) == ("{blender}", "{blenderArgs}")
        argv = [sys.executable, FAKE_BLENDER, "-b", "-y", *p["argsBefore"], p["blendfile"], *p["args"]]
        r = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=600)
        if r.returncode != 0:
            return r
    return r


def test_flamenco_job_tasks_bake_switch_and_render(addon_on, tmp_path):
    blend = make_project(tmp_path / "proj", render_size=(48, 27))
    settings = {"frames": "1-3", "bake": True, "bake_chunk_size": 2, "chunk_size": 3,
                "bake_folder": "//rayvolume_bake/", "render_output_path": str(tmp_path / "render" / "######"),
                "blendfile": str(blend), "fps": 24.0, "format": "OPEN_EXR", "image_file_extension": ".exr"}
    tasks = compile_flamenco_job(tmp_path, settings)
    assert [(t["name"], t["type"]) for t in tasks] == [
        ("bake-1,2", "rayvolume-bake"), ("bake-3", "rayvolume-bake"), ("bake-switch", "rayvolume-bake"),
        ("render-1-3", "blender")]
    # A failing bake task fails (non-zero) and names the frame; the job would stop there.
    vdb = tmp_path / "proj" / "vdb" / "fog_0003.vdb"
    os.rename(vdb, str(vdb) + ".away")
    r = run_task(tasks[1])
    assert r.returncode == 1 and "bake failed: frame 3: Fog: fog_0003.vdb not found" in r.stderr, r.stderr[-2000:]
    os.rename(str(vdb) + ".away", vdb)
    for t in tasks:     # in the job's order, which has every dependency first
        r = run_task(t)
        assert r.returncode == 0, (t["name"], r.stderr[-2000:])
    frames = [S.read_exr(str(tmp_path / "render" / f"{f:06d}.exr")) for f in (1, 2, 3)]
    assert all(f.shape == (27, 48, 3) and f.max() > 0.05 for f in frames)
    assert not np.array_equal(frames[0], frames[2])
    bpy.ops.wm.open_mainfile(filepath=str(blend))      # the job's .blend was switched and saved
    assert bpy.data.images["RV_atlas_Fog"].source == "SEQUENCE"
    assert not bpy.context.scene.rayvolume.enabled
