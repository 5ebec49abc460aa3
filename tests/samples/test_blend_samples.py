"""The committed sample scenes: complete, portable (relative .vdb paths), up to date with their
generator, small, and renderable by both Cycles and Eevee (Eevee's own volumetrics, no add-on)."""
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "blend_samples"
sys.path.insert(0, str(SAMPLES))
sys.path.insert(0, str(REPO / "tools"))
import imaging  # noqa: E402
import make_samples  # noqa: E402
from samplegen import vdb_io  # noqa: E402

NAMES = sorted(make_samples.SCENES)


@pytest.fixture
def opened(request):
    bpy.ops.wm.open_mainfile(filepath=str(SAMPLES / f"{request.param}.blend"))
    yield bpy.context.scene
    bpy.ops.wm.read_factory_settings(use_empty=True)


read_grids = vdb_io.read_vdb


def used_attributes(material):
    return {n.attribute_name for n in material.node_tree.nodes if n.type == "ATTRIBUTE"}


def test_every_generated_scene_is_committed():
    for name in NAMES:
        assert (SAMPLES / f"{name}.blend").is_file(), f"run blend_samples/make_samples.py: {name} missing"


def test_folder_is_small():
    total = sum(p.stat().st_size for p in SAMPLES.rglob("*") if p.is_file())
    assert total < 20 * 2 ** 20, f"blend_samples/ is {total / 2 ** 20:.1f} MB"


def test_committed_volumes_match_the_generator(tmp_path):
    """The .vdb files are what make_samples.py makes now: nobody edited one script and not the data."""
    make_samples.main(["--out", str(tmp_path)])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    vdbs = sorted(p.name for p in tmp_path.glob("*.vdb"))
    assert vdbs == sorted(p.name for p in SAMPLES.glob("*.vdb"))
    for name in vdbs:
        fresh, committed = read_grids(tmp_path / name), read_grids(SAMPLES / name)
        assert fresh.keys() == committed.keys(), name
        for g in fresh:
            assert fresh[g][0] == committed[g][0], f"{name}:{g} bounding box moved"
            np.testing.assert_allclose(fresh[g][1], committed[g][1], atol=1e-6, err_msg=f"{name}:{g}")


@pytest.mark.parametrize("opened", NAMES, indirect=True)
def test_scene_is_complete_and_portable(opened):
    scene = opened
    readme = bpy.data.texts.get("README")
    assert readme is not None and len(readme.as_string()) > 100, "scene text README missing"
    assert scene.camera is not None
    assert scene.frame_end > scene.frame_start
    assert scene.render.resolution_x * scene.render.resolution_y <= 320 * 180
    assert scene.view_settings.view_transform == "Standard"
    assert scene.cycles.device == "CPU" and scene.cycles.volume_biased
    assert not scene.eevee.use_shadows  # see render_settings.py: shadows cost minutes in software GL
    volumes = [o for o in scene.objects if o.type == "VOLUME"]
    assert volumes
    for ob in volumes:
        vol = ob.data
        assert vol.filepath.startswith("//"), f"{ob.name}: absolute path {vol.filepath}"
        assert Path(bpy.path.abspath(vol.filepath)).is_file()
        assert vol.grids.load(), f"{ob.name}: grids do not load from {vol.filepath}"
        grid_names = {g.name for g in vol.grids}
        for mat in vol.materials:
            missing = used_attributes(mat) - grid_names
            assert not missing, f"{ob.name}: material reads grids {missing} the file lacks"


@pytest.mark.parametrize("opened", NAMES, indirect=True)
def test_something_moves(opened):
    """Each sample is an animation: some object's world matrix differs between first and last frame."""
    scene = opened
    def poses():
        return {o.name: [v for row in o.matrix_world for v in row] for o in scene.objects}
    scene.frame_set(scene.frame_start)
    a = poses()
    scene.frame_set(scene.frame_end)
    b = poses()
    moved = [n for n in a if not np.allclose(a[n], b[n], atol=1e-4)]
    assert moved, "nothing is animated"


def _render(scene, engine, path):
    from samplegen.render_settings import eevee_engine_name
    scene.render.engine = "CYCLES" if engine == "CYCLES" else eevee_engine_name()
    scene.render.resolution_x, scene.render.resolution_y = 48, 27
    scene.cycles.samples = 16
    s = scene.render.image_settings
    s.file_format, s.color_depth, s.color_mode = "OPEN_EXR", "32", "RGB"
    scene.render.filepath = str(path)
    scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    return imaging.read_exr(path)


@pytest.mark.parametrize("opened", NAMES, indirect=True)
def test_renders_in_cycles_and_eevee(opened, tmp_path):
    """One tiny middle frame in each engine: not blank, the volume visible in both, and the two alike
    in brightness (Eevee's own froxel volumetrics are coarse at 48x27, so no tight bound here; the
    add-on's tests and the demo hold the tight one)."""
    scene = opened
    scene.frame_set((scene.frame_start + scene.frame_end) // 2)
    cycles = _render(scene, "CYCLES", tmp_path / "c.exr")
    eevee = _render(scene, "EEVEE", tmp_path / "e.exr")
    assert np.isfinite(cycles).all() and np.isfinite(eevee).all()
    assert cycles.mean() > 0.005 and eevee.mean() > 0.005, "blank render"
    assert 0.5 < eevee.mean() / cycles.mean() < 2.0, (eevee.mean(), cycles.mean())
    for ob in scene.objects:  # hiding the volumes changes the picture: they are rendered
        if ob.type == "VOLUME":
            ob.hide_render = True
    assert imaging.psnr(_render(scene, "CYCLES", tmp_path / "cb.exr"), cycles) < 35.0, "no volume in Cycles"
    assert imaging.psnr(_render(scene, "EEVEE", tmp_path / "eb.exr"), eevee) < 35.0, "no volume in Eevee"
    print(f"{Path(bpy.data.filepath).stem}: Eevee volumetrics vs Cycles {imaging.psnr(eevee, cycles):.1f} dB")


def test_unknown_scene_name_is_refused(capsys):
    with pytest.raises(SystemExit) as e:
        make_samples.main(["no_such_scene"])
    assert e.value.code == 2 and "no_such_scene" in capsys.readouterr().err


def test_write_vdb_keeps_an_identical_file_and_replaces_a_changed_one(tmp_path):
    a = np.zeros((8, 8, 8), np.float32)
    a[2:5, 3:6, 1:7] = 0.5
    path = tmp_path / "g.vdb"
    vdb_io.write_vdb(path, {"density": a}, 0.1)
    first = path.read_bytes()
    vdb_io.write_vdb(path, {"density": a}, 0.1)
    assert path.read_bytes() == first  # same voxels: the file (and its UUID) is kept
    vdb_io.write_vdb(path, {"density": 2 * a}, 0.1)
    lo, arr = vdb_io.read_vdb(path)["density"]
    assert lo == (2, 3, 1) and np.allclose(arr, 1.0)
    vdb_io.write_vdb(path, {"density": 2 * a}, 0.2)  # same voxels, other voxel size: rewritten
    assert path.read_bytes() != first and not list(tmp_path.glob("*.tmp.vdb"))


def test_write_vdb_refuses_bad_arrays(tmp_path):
    with pytest.raises(ValueError, match="density"):
        vdb_io.write_vdb(tmp_path / "x.vdb", {"density": -np.ones((4, 4, 4), np.float32)}, 0.1)
    with pytest.raises(ValueError, match="3D"):
        vdb_io.write_vdb(tmp_path / "x.vdb", {"density": np.ones((4, 4), np.float32)}, 0.1)
