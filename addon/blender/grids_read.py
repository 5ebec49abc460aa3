"""Read the grids a material needs from a Volume object into numpy arrays.

File-backed volumes are read straight from their (per-frame) file; procedural volumes (modifiers,
geometry nodes) are written out from their evaluated grids first with Volume.grids.save(), the
only way to reach their voxels from Python. Only the named grids are read.
"""
import os
import tempfile

import bpy
import numpy as np


class GridReadError(Exception):
    pass


def _openvdb():
    if hasattr(bpy.utils, "expose_bundled_modules"):
        bpy.utils.expose_bundled_modules()
    try:
        import openvdb
    except ImportError:
        import pyopenvdb as openvdb  # Blender < 4.5
    return openvdb


def _is_procedural(obj):
    return any(m.show_render or m.show_viewport for m in obj.modifiers)


def source_of(obj, depsgraph):
    """(path, is_temporary, evaluated Volume) for the frame the depsgraph is at."""
    vol = obj.evaluated_get(depsgraph).data
    grids = vol.grids
    if not grids.is_loaded:
        grids.load()
    if grids.error_message:
        raise GridReadError(f"{obj.name}: {grids.error_message}")
    if not _is_procedural(obj) and obj.data.filepath:
        path = bpy.path.abspath(grids.frame_filepath or obj.data.filepath, library=obj.data.library)
        if not os.path.isfile(path):
            raise GridReadError(f"{obj.name}: VDB file not found: {path}")
        return path, False, vol
    if len(grids) == 0:
        raise GridReadError(f"{obj.name}: the volume has no grids")
    fd, path = tempfile.mkstemp(prefix="RV_", suffix=".vdb")
    os.close(fd)
    if not grids.save(path):
        raise GridReadError(f"{obj.name}: could not save its evaluated grids")
    return path, True, vol


def read(obj, depsgraph, names):
    """-> dict with 'grids' {name: float32 array}, 'origin' (grid index of array index 0),
    'shape', 'matrix_object' (grid index -> object space, of the first grid), 'warnings', 'path'.

    Arrays cover the union of the active voxel boxes of the read grids plus one voxel of
    background (0) on every side, so the trilinear medium's fall-off to zero is inside them.
    """
    ov = _openvdb()
    path, temporary, vol = source_of(obj, depsgraph)
    try:
        available = {g.name: g for g in vol.grids}
        warnings = []
        wanted = [n for n in sorted(names) if n in available]
        for n in sorted(set(names) - set(wanted)):
            warnings.append(f"{obj.name}: the material reads grid '{n}', which the volume lacks")
        if not wanted:
            listed = ", ".join(sorted(names)) or "none"
            raise GridReadError(f"{obj.name}: none of the grids the material reads ({listed}) exist")
        vdb = {}
        for n in wanted:
            try:
                vdb[n] = ov.read(path, n)
            except Exception as e:  # openvdb raises its own exception types
                raise GridReadError(f"{obj.name}: cannot read grid '{n}' from {path}: {e}") from None
        first = available[wanted[0]]
        first.load()
        matrix = [list(r) for r in first.matrix_object]
        for n in wanted[1:]:
            available[n].load()
            if any(abs(a - b) > 1e-6 for ra, rb in zip(matrix, available[n].matrix_object) for a, b in zip(ra, rb)):
                warnings.append(f"{obj.name}: grid '{n}' has another transform than '{wanted[0]}'; "
                                "it is read voxel-for-voxel")
        boxes = [g.evalActiveVoxelBoundingBox() for g in vdb.values() if g.activeVoxelCount() > 0]
        if not boxes:
            raise GridReadError(f"{obj.name}: the grids are empty")
        lo = np.min([b[0] for b in boxes], axis=0) - 1
        hi = np.max([b[1] for b in boxes], axis=0) + 1
        shape = tuple(int(x) for x in hi - lo + 1)
        arrays = {}
        for n, g in vdb.items():
            channels = 3 if "Vec3" in type(g).__name__ else 1
            arr = np.zeros(shape + ((3,) if channels == 3 else ()), dtype=np.float32)
            if "Float" in type(g).__name__ or channels == 3 or "Double" in type(g).__name__:
                g.copyToArray(arr, ijk=tuple(int(x) for x in lo))
            else:
                warnings.append(f"{obj.name}: grid '{n}' of type {type(g).__name__} is not supported, read as 0")
            arrays[n] = arr
        return {"grids": arrays, "origin": tuple(int(x) for x in lo), "shape": shape,
                "matrix_object": matrix, "warnings": warnings, "path": path}
    finally:
        if temporary:
            try:
                os.remove(path)
            except OSError:
                pass
