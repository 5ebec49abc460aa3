"""numpy arrays <-> OpenVDB files, through the openvdb module that Blender bundles."""
from pathlib import Path

import numpy as np

TOLERANCE = 1e-4  # values below become inactive background, which keeps the files small


def _openvdb():
    import bpy
    bpy.utils.expose_bundled_modules()  # makes Blender's bundled openvdb importable in the bpy module
    import openvdb
    return openvdb


def read_vdb(path):
    """{grid name: (index of the active bounding box's minimum corner, dense float32 array over it)}."""
    ov = _openvdb()
    grids, _ = ov.readAll(str(path))
    out = {}
    for g in grids:
        lo, hi = g.evalActiveVoxelBoundingBox()
        a = np.zeros(tuple(h - l + 1 for l, h in zip(lo, hi)), np.float32)
        g.copyToArray(a, ijk=lo)
        out[g.name] = (tuple(lo), a)
    return out


def write_vdb(path, grids, voxel_size):
    """grids: {name: float32 array (x, y, z)}. Voxel (i, j, k) has its centre at voxel_size * (i, j, k).

    An existing file holding the same voxels is left as it is: OpenVDB stamps every file with a fresh
    UUID, so rewriting it would show the committed sample as changed when nothing is."""
    ov = _openvdb()
    out = []
    for name, arr in grids.items():
        arr = np.ascontiguousarray(arr, dtype=np.float32)
        if arr.ndim != 3 or not np.all(np.isfinite(arr)) or arr.min() < 0.0:
            raise ValueError(f"grid {name!r}: need a finite, non-negative 3D array, got shape {arr.shape}")
        g = ov.FloatGrid()
        g.copyFromArray(arr, tolerance=TOLERANCE)
        g.name = name
        g.transform = ov.createLinearTransform(voxelSize=voxel_size)
        out.append(g)
    path = Path(path)
    tmp = path.with_suffix(".tmp.vdb")
    ov.write(str(tmp), grids=out)
    if path.exists() and _same_voxels(tmp, path, voxel_size):
        tmp.unlink()
    else:
        tmp.replace(path)
    return str(path)


def _same_voxels(a, b, voxel_size):
    try:
        ga, gb = read_vdb(a), read_vdb(b)
        ov = _openvdb()
        sizes = {g.transform.voxelSize()[0] for g in ov.readAll(str(b))[0]}
    except (OSError, RuntimeError, ValueError):
        return False
    return (len(sizes) == 1 and np.isclose(sizes.pop(), voxel_size) and ga.keys() == gb.keys()
            and all(ga[n][0] == gb[n][0] and np.array_equal(ga[n][1], gb[n][1]) for n in ga))
