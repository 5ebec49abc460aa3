"""numpy arrays <-> OpenVDB files, through the openvdb module that Blender bundles."""
from pathlib import Path

import numpy as np

TOLERANCE = 1e-4  # values below become inactive background, which keeps the files small


def _openvdb():
    """Blender's bundled openvdb module, or None (the bpy 4.2 wheel has none)."""
    import bpy
    if not hasattr(bpy.utils, "expose_bundled_modules"):
        return None
    bpy.utils.expose_bundled_modules()  # makes Blender's bundled openvdb importable in the bpy module
    try:
        import openvdb
    except ImportError:
        return None
    return openvdb


def _pure():
    """The add-on's pure-Python OpenVDB reader/writer (addon/logic/vdb_io.py), loaded by path."""
    import importlib.util
    src = Path(__file__).resolve().parents[2] / "addon" / "logic" / "vdb_io.py"
    spec = importlib.util.spec_from_file_location("rayvolume_vdb_io", src)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def read_vdb(path):
    """{grid name: (index of the active bounding box's minimum corner, dense float32 array over it)}."""
    ov = _openvdb()
    if ov is None:
        out = {}
        for name, g in _pure().read(str(path)).items():
            lo, hi = g.active_bbox()
            out[name] = (tuple(int(x) for x in lo), g.to_dense(lo, hi - lo + 1))
        return out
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
        if ov is None:
            out.append(_pure().Grid.from_dense(name, arr, voxel_size=voxel_size, tolerance=TOLERANCE))
            continue
        g = ov.FloatGrid()
        g.copyFromArray(arr, tolerance=TOLERANCE)
        g.name = name
        g.transform = ov.createLinearTransform(voxelSize=voxel_size)
        out.append(g)
    path = Path(path)
    tmp = path.with_suffix(".tmp.vdb")
    if ov is None:
        _pure().write(str(tmp), out)
    else:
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
        if ov is None:
            sizes = {float(g.voxel_size()[0]) for g in _pure().read(str(b)).values()}
        else:
            sizes = {g.transform.voxelSize()[0] for g in ov.readAll(str(b))[0]}
    except (OSError, RuntimeError, ValueError):
        return False
    return (len(sizes) == 1 and np.isclose(sizes.pop(), voxel_size) and ga.keys() == gb.keys()
            and all(ga[n][0] == gb[n][0] and np.array_equal(ga[n][1], gb[n][1]) for n in ga))
