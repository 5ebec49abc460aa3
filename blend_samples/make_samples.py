"""Generate the sample scenes: procedural volumes (numpy -> OpenVDB) and the .blend files using them.

Run from anywhere with the project's venv (bpy wheel):
    .venv/bin/python blend_samples/make_samples.py [NAME ...]
Writes blend_samples/<name>.blend next to its .vdb files, with relative paths ('//<name>.vdb'), so the
folder can be moved or cloned. Seeded: re-running gives the same volumes.
"""
import argparse
import sys
from pathlib import Path

import bpy

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from samplegen import (scene_coloured_smoke, scene_fog_trees, scene_paper_planes,  # noqa: E402
                       scene_smoke_through_fog, scene_tissue_instrument)

# name -> build(folder); paper planes gives two files (orthographic and chase camera) on one cloud volume.
SCENES = {
    "fog_trees": scene_fog_trees.build,
    "paper_planes_ortho": scene_paper_planes.build_ortho,
    "paper_planes_chase": scene_paper_planes.build_chase,
    "smoke_through_fog": scene_smoke_through_fog.build,
    "tissue_instrument": scene_tissue_instrument.build,
    "coloured_smoke": scene_coloured_smoke.build,
}


def make(name, folder):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.filepaths.save_version = 0  # no .blend1 backups in the repository
    SCENES[name](folder)
    blend = folder / f"{name}.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), compress=True)
    bpy.ops.file.make_paths_relative()  # '//x.vdb': works wherever the folder is cloned to
    bpy.ops.wm.save_mainfile(compress=True)
    for vol in bpy.data.volumes:
        if not vol.filepath.startswith("//"):
            raise RuntimeError(f"{blend.name}: volume {vol.name!r} kept an absolute path {vol.filepath!r}")
    return blend


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("names", nargs="*", help=f"scenes to build (default all): {', '.join(SCENES)}")
    ap.add_argument("--out", type=Path, default=HERE, help="folder for .blend and .vdb files")
    args = ap.parse_args(argv)
    unknown = [n for n in args.names if n not in SCENES]
    if unknown:
        ap.error(f"unknown scene(s) {unknown}; choose from {list(SCENES)}")
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.names or SCENES:
        print(f"built {make(name, args.out.resolve())}", flush=True)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
