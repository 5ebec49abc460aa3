"""Read the grids a material needs from a Volume object into numpy arrays.

File-backed volumes are read straight from their (per-frame) file; procedural volumes (modifiers,
geometry nodes) are written out from their evaluated grids first with Volume.grids.save(), the
only way to reach their voxels from Python. Only the named grids are read: with the openvdb module
Blender bundles (4.5+), else (the bpy 4.2 wheel has none) with the pure-Python logic.vdb_io.
"""
import os
import tempfile

import bpy
import numpy as np

from ...logic import camera_math, memory, vdb_io


class GridReadError(Exception):
    pass


def density_scale(obj, depsgraph):
    """The factor Blender's renderers put on this volume's coefficients for its object's scale."""
    return camera_math.density_scale(obj.evaluated_get(depsgraph).matrix_world,
                                     obj.data.render.space == "OBJECT")


# Where Blender's renderers put a grid's voxel (i, j, k), in index space: at the integer index
# (OpenVDB's convention) from Blender 5.0 on; Blender 4.x, Cycles and Eevee alike, render it half a
# voxel further along each index axis (measured on 4.2.23: Cycles with the volume moved by -1/2
# voxel matches Cycles 5.0 at 71 dB, unmoved 35 dB). The ray-volume follows the renderer it is
# composited with. A rendering convention with no RNA to ask, hence the version test.
RENDER_INDEX_OFFSET = 0.0 if bpy.app.version >= (5, 0, 0) else 0.5


def _openvdb():
    if hasattr(bpy.utils, "expose_bundled_modules"):
        bpy.utils.expose_bundled_modules()
    try:
        import openvdb
    except ImportError:
        try:
            import pyopenvdb as openvdb  # Blender < 4.5 (the application, not the bpy wheel)
        except ImportError:
            return None
    return openvdb


def _read_openvdb(ov, obj, path, names):
    """{name: (active box (lo, hi) or None, channels or None if unsupported, fill(array, lo))}."""
    out = {}
    for n in names:
        try:
            g = ov.read(path, n)
        except Exception as e:  # openvdb raises its own exception types
            raise GridReadError(f"{obj.name}: cannot read grid '{n}' from {path}: {e}") from None
        box = g.evalActiveVoxelBoundingBox() if g.activeVoxelCount() > 0 else None
        kind = type(g).__name__
        channels = 3 if "Vec3" in kind else (1 if ("Float" in kind or "Double" in kind) else None)
        out[n] = (box, channels, lambda arr, lo, g=g: g.copyToArray(arr, ijk=tuple(int(x) for x in lo)))
    return out


def _read_vdb_io(obj, path, names):
    try:
        types = {n: t for n, t, _ in vdb_io.read_header(path)[1]}
        readable = [n for n in names if vdb_io.value_type_of(types.get(n, "")) is not None]
        grids = vdb_io.read(path, readable)
    except vdb_io.VDBError as e:
        raise GridReadError(f"{obj.name}: cannot read grids {', '.join(names)}: {e}") from None
    out = {n: (None, None, None) for n in names if n not in readable}   # warned as unsupported
    for n, g in grids.items():
        def fill(arr, lo, g=g):
            arr[...] = g.to_dense(lo, arr.shape[:3])
        out[n] = (g.active_bbox(), g.channels, fill)
    return out


def _translation(d):
    t = np.eye(4)
    t[:3, 3] = d
    return t


def _is_procedural(obj):
    return any(m.show_render or m.show_viewport for m in obj.modifiers)


def source_of(obj, depsgraph):
    """(path, is_temporary, evaluated Volume) for the frame the depsgraph is at."""
    vol = obj.evaluated_get(depsgraph).data
    grids = vol.grids
    if not grids.is_loaded:
        grids.load()
    if grids.error_message:
        # Blender 4.2 keeps the error of a file it tried for an earlier state (a sequence still
        # being set up, for one) after the right frame's file loaded: load once more to be sure.
        grids.unload()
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


# Non-finite voxels (docs/memory.md, "Non-finite voxels"): NaN and -inf are read as 0, +inf as
# this value, which makes any voxel opaque (an optical depth of 10^4 over a 0.01 voxel); the report
# counts them. The core refuses non-finite media, which would refuse the whole volume.
INF_VALUE = 1.0e6


def _finite(arr, obj, name, warnings):
    bad = ~np.isfinite(arr)
    n = int(np.count_nonzero(bad))
    if n:
        pos = np.isposinf(arr)
        arr[bad] = 0.0
        arr[pos] = INF_VALUE
        warnings.append(f"{obj.name}: {n} voxels of grid '{name}' are not finite (NaN or infinite); "
                        f"NaN and -inf read as 0, +inf as {INF_VALUE:g}")


def read(obj, depsgraph, names, budget=None):
    """-> dict with 'grids' {name: float32 array}, 'origin' (grid index of array index 0),
    'shape', 'matrix_object' (grid index -> object space of the first grid, as this Blender renders
    it: see RENDER_INDEX_OFFSET), 'warnings', 'path'.

    Arrays cover the union of the active voxel boxes of the read grids plus one voxel of
    background (0) on every side, so the trilinear medium's fall-off to zero is inside them.
    budget: bytes (logic/memory.py); a box over it raises GridReadError before any array is made.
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
        vdb = _read_openvdb(ov, obj, path, wanted) if ov else _read_vdb_io(obj, path, wanted)
        first = available[wanted[0]]
        first.load()
        raw = [list(r) for r in first.matrix_object]
        matrix = (np.array(raw, float) @ _translation(RENDER_INDEX_OFFSET)).tolist()
        for n in wanted[1:]:
            available[n].load()
            if any(abs(a - b) > 1e-6 for ra, rb in zip(raw, available[n].matrix_object) for a, b in zip(ra, rb)):
                warnings.append(f"{obj.name}: grid '{n}' has another transform than '{wanted[0]}'; "
                                "it is read voxel-for-voxel")
        boxes = [box for box, _, _ in vdb.values() if box is not None]
        if not boxes:
            raise GridReadError(f"{obj.name}: the grids are empty")
        lo = np.min([b[0] for b in boxes], axis=0) - 1
        hi = np.max([b[1] for b in boxes], axis=0) + 1
        shape = tuple(int(x) for x in hi - lo + 1)
        if budget is not None:
            channels = sum(c or 1 for _, c, _ in vdb.values())
            why = memory.check_read(shape, channels, budget)
            if why:
                raise GridReadError(f"{obj.name}: {why}")
        arrays = {}
        for n, (_, channels, fill) in vdb.items():
            # fill() writes every voxel of the box, background included (openvdb's copyToArray
            # copies to dense, vdb_io's to_dense likewise): no zeroing pass first.
            arr = np.empty(shape + ((3,) if channels == 3 else ()), dtype=np.float32) if channels \
                else np.zeros(shape, dtype=np.float32)
            if channels:
                fill(arr, lo)
                _finite(arr, obj, n, warnings)
            else:
                warnings.append(f"{obj.name}: grid '{n}' is of a type that is not supported, read as 0")
            arrays[n] = arr
        return {"grids": arrays, "origin": tuple(int(x) for x in lo), "shape": shape,
                "matrix_object": matrix, "warnings": warnings, "path": path}
    finally:
        if temporary:
            try:
                os.remove(path)
            except OSError:
                pass
