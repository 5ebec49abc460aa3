"""Bake to EXR sequences; the extension package builds and validates with Blender's own tool."""
import glob
import os
import subprocess
import sys

import bpy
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
