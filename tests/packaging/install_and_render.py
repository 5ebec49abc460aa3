"""Run in a fresh Python (HOME = a scratch folder): install the extension zip, enable it, render a sample.

    python install_and_render.py ZIP BLEND OUT_DIR SIZE
Prints one line 'RESULT {json}' for the test to read. The venv's own rayvolume_core is hidden, so the
core that runs is the wheel from inside the zip.
"""
import importlib.machinery
import json
import sys
import sysconfig
from pathlib import Path

VENV_SITE = Path(sysconfig.get_paths()["purelib"]).resolve()


class HideVenvCore:
    """Finds rayvolume_core everywhere on sys.path except the venv's site-packages (`make core`)."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        if name != "rayvolume_core":
            return None
        paths = [p for p in sys.path if Path(p or ".").resolve() != VENV_SITE]
        return importlib.machinery.PathFinder.find_spec(name, paths)


sys.meta_path.insert(0, HideVenvCore)

import bpy  # noqa: E402


def render_exr(scene, engine, path, size):
    scene.render.engine = engine
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    s = scene.render.image_settings
    s.file_format, s.color_depth, s.color_mode = "OPEN_EXR", "32", "RGB"
    scene.render.filepath = str(path)
    scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    bpy.utils.expose_bundled_modules()
    import OpenImageIO as oiio
    import numpy as np
    inp = oiio.ImageInput.open(str(path))
    px = np.asarray(inp.read_image("float"))[..., :3]
    inp.close()
    return px


def main(zip_path, blend, out, size):
    out = Path(out)
    res = {"install": sorted(bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True))}
    res["enabled"] = "bl_ext.user_default.rayvolume" in bpy.context.preferences.addons
    try:  # bpy.ops.<x>.<y> always exists as a name; get_rna_type() fails unless it is registered
        res["has_setup"] = bpy.ops.rayvolume.setup.get_rna_type().identifier != ""
    except KeyError:
        res["has_setup"] = False
    import rayvolume_core
    res["core_file"] = str(Path(rayvolume_core.__file__).resolve())
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    res["enabled_after_open"] = "bl_ext.user_default.rayvolume" in bpy.context.preferences.addons
    res["setup"] = sorted(bpy.ops.rayvolume.setup())
    res["is_setup"] = bool(scene.rayvolume.is_setup)
    import numpy as np
    engines = {e.identifier for e in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    eevee_name = "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in engines else "BLENDER_EEVEE"
    eevee = render_exr(scene, eevee_name, out / "eevee.exr", size)
    bpy.ops.rayvolume.remove()
    c = scene.cycles
    c.device, c.samples, c.volume_biased, c.volume_step_rate = "CPU", 64, True, 0.25
    c.use_denoising = c.use_adaptive_sampling = False
    cycles = render_exr(scene, "CYCLES", out / "cycles.exr", size)
    mse = float(np.mean((eevee.astype(np.float64) - cycles) ** 2))
    res["psnr_db"] = 99.0 if mse == 0 else 10.0 * np.log10(1.0 / mse)
    res["eevee_mean"] = float(eevee.mean())
    res["cycles_mean"] = float(cycles.mean())
    print("RESULT " + json.dumps(res), flush=True)


if __name__ == "__main__":
    zip_path, blend, out, size = sys.argv[1:5]
    main(zip_path, blend, out, tuple(int(v) for v in size.split("x")))
