"""numpy arrays -> OpenVDB file, through the openvdb module that Blender bundles."""
import numpy as np


def _openvdb():
    import bpy
    bpy.utils.expose_bundled_modules()  # makes Blender's bundled openvdb importable in the bpy module
    import openvdb
    return openvdb


def write_vdb(path, grids, voxel_size):
    """grids: {name: float32 array (x, y, z)}. Voxel (i, j, k) has its centre at voxel_size * (i, j, k).

    Values below 1e-4 become inactive background (tolerance), which keeps the files small."""
    ov = _openvdb()
    out = []
    for name, arr in grids.items():
        arr = np.ascontiguousarray(arr, dtype=np.float32)
        if arr.ndim != 3 or not np.all(np.isfinite(arr)) or arr.min() < 0.0:
            raise ValueError(f"grid {name!r}: need a finite, non-negative 3D array, got shape {arr.shape}")
        g = ov.FloatGrid()
        g.copyFromArray(arr, tolerance=1e-4)
        g.name = name
        g.transform = ov.createLinearTransform(voxelSize=voxel_size)
        out.append(g)
    ov.write(str(path), grids=out)
    return str(path)
