"""Bake to EXR sequences; the extension package builds and validates with Blender's own tool."""
import glob
import json
import os
import subprocess
import sys

import bpy
import pytest
import numpy as np

import scenes as S
from addon.blender import names


def test_bake_writes_exr_sequence_and_switches_images(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "fog.vdb", {"density": S.ball(10)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material())
    cam = S.camera((3, -3, 2), (0.5, 0.5, 0.5))
    cam.keyframe_insert("location", frame=1)
    cam.location = (2, -1, 1.5)
    cam.keyframe_insert("location", frame=2)
    scene = bpy.context.scene
    scene.frame_set(1)
    bpy.ops.rayvolume.setup()
    live = np.array(bpy.data.images["RV_atlas_Fog"].pixels[:]).reshape(-1, 4)
    out = tmp_path / "bake"
    assert bpy.ops.rayvolume.bake(frame_start=1, frame_end=2, directory=str(out)) == {"FINISHED"}
    files = sorted(os.path.basename(f) for f in glob.glob(str(out / "*.exr")))
    assert files == ["RV_atlas_Fog_0001.exr", "RV_atlas_Fog_0002.exr"]
    img = bpy.data.images["RV_atlas_Fog"]
    assert img.source == "SEQUENCE" and not scene.rayvolume.enabled
    # The EXR holds the same values as the live image (top row first in the file).
    baked = S.read_exr(str(out / "RV_atlas_Fog_0001.exr"))
    w, h = img.size
    assert np.allclose(baked[::-1].reshape(-1, 3), live[:, :3], atol=1e-6)
    f1, f2 = (S.read_exr(str(out / f)) for f in files)
    assert not np.allclose(f1, f2)          # the camera moved between the frames
    # remove() also takes away the keyframes the bake added.
    bpy.ops.rayvolume.remove()
    assert not [d for d in list(bpy.data.actions) + list(bpy.data.images) if d.get(names.TAG) is not None]


def test_extension_builds_and_validates(tmp_path):
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    tool = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli",
                        "blender_ext.py")
    src = os.path.join(root, "addon")
    r = subprocess.run([sys.executable, tool, "validate", src], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    out = tmp_path / "dist"
    out.mkdir()
    r = subprocess.run([sys.executable, tool, "build", "--source-dir", src, "--output-dir", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert glob.glob(str(out / "rayvolume-*.zip"))


INSTALL_SCRIPT = r'''
import sys, bpy, numpy as np
zip_path, vdb = sys.argv[1], sys.argv[2]
assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                enable_on_install=True) == {"FINISHED"}
assert "bl_ext.user_default.rayvolume" in bpy.context.preferences.addons.keys()
bpy.ops.wm.read_homefile(use_empty=True)   # (factory settings would disable the extension)
assert hasattr(bpy.ops.rayvolume, "setup")
try:
    bpy.utils.expose_bundled_modules()
    import openvdb
except (AttributeError, ImportError):   # bpy 4.2: the packaged add-on's own VDB writer
    from bl_ext.user_default.rayvolume.logic import vdb_io
    vdb_io.write(vdb, [vdb_io.Grid.from_dense("density", np.ones((6, 6, 6), np.float32))])
else:
    g = openvdb.FloatGrid()
    g.copyFromArray(np.ones((6, 6, 6), np.float32))
    g.name = "density"
    openvdb.write(vdb, grids=[g])
vol = bpy.data.volumes.new("Fog"); vol.filepath = vdb
ob = bpy.data.objects.new("Fog", vol); bpy.context.scene.collection.objects.link(ob)
m = bpy.data.materials.new("M")
m.use_nodes = True  # before Blender 5.0 a new material has no node tree until this
nt = m.node_tree; nt.nodes.clear()
out = nt.nodes.new("ShaderNodeOutputMaterial"); pv = nt.nodes.new("ShaderNodeVolumePrincipled")
nt.links.new(pv.outputs[0], out.inputs["Volume"]); vol.materials.append(m)
cd = bpy.data.cameras.new("C"); cam = bpy.data.objects.new("C", cd)
bpy.context.scene.collection.objects.link(cam); cam.location = (3, -12, 3); bpy.context.scene.camera = cam
assert bpy.ops.rayvolume.setup() == {"FINISHED"}
assert "RV_hull_Fog" in bpy.data.objects
assert bpy.ops.rayvolume.remove() == {"FINISHED"}
assert "RV_hull_Fog" not in bpy.data.objects
print("EXTENSION-OK")
'''


def test_extension_installs_enables_and_runs(tmp_path):
    """Installed as a real extension (bl_ext.user_default.rayvolume): relative imports work."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    tool = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli",
                        "blender_ext.py")
    out = tmp_path / "dist"
    out.mkdir()
    subprocess.run([sys.executable, tool, "build", "--source-dir", os.path.join(root, "addon"),
                    "--output-dir", str(out)], check=True, capture_output=True)
    zip_path = glob.glob(str(out / "rayvolume-*.zip"))[0]
    script = tmp_path / "install.py"
    script.write_text(INSTALL_SCRIPT)
    home = tmp_path / "home"
    home.mkdir()
    # A scratch HOME / user resources, so the user's own Blender configuration is untouched.
    env = dict(os.environ, HOME=str(home), BLENDER_USER_RESOURCES=str(home / "blender"))
    r = subprocess.run([sys.executable, str(script), zip_path, str(tmp_path / "fog.vdb")],
                       capture_output=True, text=True, env=env, cwd=str(tmp_path), timeout=300)
    assert "EXTENSION-OK" in r.stdout, r.stdout[-3000:] + r.stderr[-3000:]


# -- issue 18: bake defects ------------------------------------------------------------------------
def _fog_scene(tmp_path, frames=2):
    path = S.write_vdb(tmp_path / "fog.vdb", {"density": S.ball(10)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material())
    cam = S.camera((3, -3, 2), (0.5, 0.5, 0.5))
    for f in range(1, frames + 1):
        cam.location = (3 - 0.5 * f, -3 + f, 2)
        cam.keyframe_insert("location", frame=f)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    scene.frame_set(1)
    return scene


def test_setup_and_bake_again_after_a_bake(addon_on, tmp_path):
    scene = _fog_scene(tmp_path)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    out = str(tmp_path / "bake")
    assert bpy.ops.rayvolume.bake(frame_start=1, frame_end=2, directory=out) == {"FINISHED"}
    first = S.read_exr(os.path.join(out, "RV_atlas_Fog_0002.exr"))
    # Bake again: the same files, the images a sequence again.
    assert bpy.ops.rayvolume.bake(frame_start=1, frame_end=2, directory=out) == {"FINISHED"}
    assert np.array_equal(S.read_exr(os.path.join(out, "RV_atlas_Fog_0002.exr")), first)
    assert bpy.data.images["RV_atlas_Fog"].source == "SEQUENCE"
    # Set Up after a bake: live again, per-frame updates on.
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    img = bpy.data.images["RV_atlas_Fog"]
    assert img.source == "GENERATED" and scene.rayvolume.enabled
    from addon.blender.build import volume_update
    n = volume_update.build_count
    scene.frame_set(2)
    assert volume_update.build_count == n + 1
    px = np.empty(img.size[0] * img.size[1] * 4, np.float32)
    img.pixels.foreach_get(px)
    assert np.allclose(first[::-1].reshape(-1, 3), px.reshape(-1, 4)[:, :3], atol=1e-6)
    bpy.ops.rayvolume.remove()


def test_remove_after_a_bake_restores_per_frame_updates(addon_on, tmp_path):
    scene = _fog_scene(tmp_path)
    bpy.ops.rayvolume.setup()
    assert bpy.ops.rayvolume.bake(frame_start=1, frame_end=2, directory=str(tmp_path / "bake")) == {"FINISHED"}
    assert not scene.rayvolume.enabled      # baked: the handlers keep off the sequence
    bpy.ops.rayvolume.remove()
    assert scene.rayvolume.enabled
    from addon.blender.build import volume_update
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    n = volume_update.build_count
    scene.frame_set(2)
    assert volume_update.build_count == n + 1
    bpy.ops.rayvolume.remove()


def test_bake_stops_at_a_missing_vdb_frame(addon_on, tmp_path):
    for f in (1, 2, 3):
        S.write_vdb(tmp_path / f"fog_{f:04d}.vdb", {"density": S.ball(10, radius=0.2 + 0.05 * f)}, voxel_size=0.1)
    fog = S.volume_object(str(tmp_path / "fog_0001.vdb"), material=S.fog_material())
    fog.data.is_sequence = True
    fog.data.frame_start, fog.data.frame_duration = 1, 3
    S.camera((3, -3, 2), (0.5, 0.5, 0.5))
    scene = bpy.context.scene
    scene.frame_set(1)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    os.remove(tmp_path / "fog_0002.vdb")
    out = tmp_path / "bake"
    with pytest.raises(RuntimeError) as e:      # an operator's ERROR report raises from bpy.ops
        bpy.ops.rayvolume.bake(frame_start=1, frame_end=3, directory=str(out))
    assert "frame 2" in str(e.value) and "fog_0002.vdb" in str(e.value)
    left = sorted(os.path.basename(f) for f in glob.glob(str(out / "*")))
    assert not any("0002" in f or "0003" in f for f in left), left
    assert bpy.data.images["RV_atlas_Fog"].source == "GENERATED"   # not switched to a broken sequence
    bpy.ops.rayvolume.remove()


def test_bake_refuses_a_relative_folder_in_an_unsaved_file(addon_on, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    scene = _fog_scene(tmp_path)
    bpy.ops.rayvolume.setup()
    assert not bpy.data.filepath and scene.rayvolume.cache_directory == "//rayvolume_bake/"
    with pytest.raises(RuntimeError) as e:
        bpy.ops.rayvolume.bake(frame_start=1, frame_end=1)
    assert "save" in str(e.value).lower() and "//rayvolume_bake/" in str(e.value)
    assert not os.path.exists(tmp_path / "rayvolume_bake")
    assert not glob.glob(str(tmp_path / "**" / "*.exr"), recursive=True)
    bpy.ops.rayvolume.remove()


def test_write_exr_writes_under_a_temporary_name_both_ways(addon_on, tmp_path, monkeypatch):
    """With OpenImageIO and without it (the bpy 4.2 wheel), the EXR appears only under its final name."""
    from addon.blender import bake
    rgba = np.random.default_rng(1).random((5, 7, 4), dtype=np.float32)
    for oiio in (True, False):
        if not oiio:
            monkeypatch.setattr(bake, "_oiio", lambda: None)
        path = tmp_path / f"RV_atlas_X_{int(oiio):04d}.exr"
        bake.write_exr(str(path), rgba)
        assert os.listdir(tmp_path).count(path.name) == 1
        assert np.array_equal(S.read_exr(str(path)), rgba[::-1, :, :3])
    assert sorted(os.listdir(tmp_path)) == ["RV_atlas_X_0000.exr", "RV_atlas_X_0001.exr"]   # no .part left
    assert not [i for i in bpy.data.images if i.name.startswith("RV_bake_scratch")]


def test_baked_constants_hold_between_frames(addon_on, tmp_path):
    """Sub-frames (motion blur) show the frame's image, so its constants must not blend into the next
    frame's: a grid that grows between frames 1 and 2 has frame 1's size at frame 1.5."""
    for f, n in ((1, 8), (2, 12)):
        S.write_vdb(tmp_path / f"fog_{f:04d}.vdb", {"density": S.slab((n, n, n))}, voxel_size=0.1)
    fog = S.volume_object(str(tmp_path / "fog_0001.vdb"), material=S.fog_material())
    fog.data.is_sequence = True
    fog.data.frame_start, fog.data.frame_duration = 1, 2
    S.camera((3, -3, 2), (0.5, 0.5, 0.5))
    scene = bpy.context.scene
    scene.frame_set(1)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert bpy.ops.rayvolume.bake(frame_start=1, frame_end=2, directory=str(tmp_path / "bake")) == {"FINISHED"}
    nx = bpy.data.node_groups["RV_sampler_Fog"].nodes["RV_nx"].outputs[0]
    seen = []
    for f, sub in ((1, 0.0), (1, 0.5), (2, 0.0)):
        scene.frame_set(f, subframe=sub)
        seen.append(nx.default_value)
    assert seen[0] == seen[1] < seen[2], seen        # before: 10, 12, 14 (Bezier keys)
    bpy.ops.rayvolume.remove()


def test_switch_refuses_records_that_do_not_match_the_scene_and_changes_nothing(addon_on, tmp_path):
    scene = _fog_scene(tmp_path)
    bpy.ops.rayvolume.setup()
    out = tmp_path / "bake"
    assert bpy.ops.rayvolume.bake(frame_start=1, frame_end=2, directory=str(out), step="WRITE") == {"FINISHED"}
    assert bpy.data.images["RV_atlas_Fog"].source == "GENERATED" and scene.rayvolume.enabled   # WRITE only
    rec = json.loads((out / "RV_bake_0002.json").read_text())
    rec["volumes"]["Fog"]["constants"]["RV_sampler_Fog"][0][0] = "RV_no_such_node"
    (out / "RV_bake_0002.json").write_text(json.dumps(rec))
    with pytest.raises(RuntimeError) as e:
        bpy.ops.rayvolume.bake(frame_start=1, frame_end=2, directory=str(out), step="SWITCH")
    assert "frame 2: RV_sampler_Fog is not as it was" in str(e.value)
    grp = bpy.data.node_groups["RV_sampler_Fog"]
    assert grp.animation_data is None and bpy.data.images["RV_atlas_Fog"].source == "GENERATED"
    assert scene.rayvolume.enabled
    os.remove(out / "RV_bake_0002.json")
    with pytest.raises(RuntimeError) as e:
        bpy.ops.rayvolume.bake(frame_start=1, frame_end=2, directory=str(out), step="SWITCH")
    assert "frame 2: not baked" in str(e.value)
    bpy.ops.rayvolume.remove()
