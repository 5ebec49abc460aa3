"""Ray-volume buffer: accumulated colour C and transmittance t from an eye to every voxel.

The medium is the trilinear interpolation of the voxel samples, zero outside the grid.  Voxel
(i, j, k) has its centre at index-space point (i, j, k); ``index_to_world`` maps index steps to
world lengths, so extinction and emission are per world unit.
"""

from __future__ import annotations

import math

import numpy as np

from . import _core

__all__ = ["build", "build_exact", "cpu_count", "last_build_stats", "INTERPOLATIONS", "SUBGRIDS",
           "DEFAULT_TOLERANCE"]
__version__ = "0.1.0"

INTERPOLATIONS = ("linear", "cubic")
SUBGRIDS = (1, 3, "adaptive")
# subgrid="adaptive": a shell is refined where its indicator (docs/method.md, section 5) reaches this
DEFAULT_TOLERANCE = 0.01
cpu_count = _core.cpu_count
_last_stats = None


def last_build_stats():
    """What the last build() in this process did: a dict (see build's ``stats``), or None."""
    return None if _last_stats is None else dict(_last_stats)


def _tolerance(value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"tolerance must be a number >= 0, not {type(value).__name__}")
    value = float(value)
    if math.isnan(value) or value < 0.0:
        raise ValueError(f"tolerance must be a number >= 0, not {value}")
    return min(value, 1.0e300)


def _stats_dict(subgrid, counts):
    """counts: per channel build (shells, refined shells, voxels, refined voxels) or None."""
    if subgrid != "adaptive":
        return {"subgrid": subgrid, "refined_fraction": 1.0 if subgrid == 3 else 0.0}
    shells = sum(c[0] for c in counts)
    rshells = sum(c[1] for c in counts)
    voxels = sum(c[2] for c in counts)
    rvoxels = sum(c[3] for c in counts)
    return {"subgrid": "adaptive", "refined_fraction": rvoxels / voxels if voxels else 0.0,
            "refined_voxels": rvoxels, "voxels": voxels, "refined_shells": rshells, "shells": shells}


def _float32_array(value, name, ndim_options):
    if not isinstance(value, np.ndarray):
        raise TypeError(f"{name} must be a numpy float32 array, not {type(value).__name__}")
    if value.dtype != np.float32:
        raise TypeError(f"{name} must have dtype float32, not {value.dtype}")
    if value.ndim not in ndim_options:
        raise ValueError(f"{name} must have {' or '.join(map(str, ndim_options))} dimensions, not {value.ndim}")
    if not value.flags.c_contiguous:
        raise ValueError(f"{name} must be C-contiguous (use numpy.ascontiguousarray)")
    return value


def _vector(value, name):
    try:
        v = [float(x) for x in value]
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a sequence of 3 numbers") from None
    if len(v) != 3:
        raise ValueError(f"{name} must have 3 components, not {len(v)}")
    if not all(math.isfinite(x) for x in v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def _matrix(value):
    if value is None:
        return [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    m = np.asarray(value, dtype=np.float64)
    if m.shape != (3, 3):
        raise ValueError(f"index_to_world must be a 3x3 matrix, not shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError("index_to_world must be finite")
    scale = float(np.abs(m).max())
    if scale == 0.0 or abs(np.linalg.det(m)) <= 1e-12 * scale**3:
        raise ValueError("index_to_world must be an invertible 3x3 matrix")
    return [float(x) for x in m.reshape(-1)]


def _view(eye, direction):
    if (eye is None) == (direction is None):
        raise ValueError("give exactly one of eye (perspective) and direction (orthographic)")
    if eye is not None:
        return _vector(eye, "eye"), False
    d = _vector(direction, "direction")
    if not any(d):
        raise ValueError("direction must not be zero")
    return d, True


def _plane(origin, direction, matrix):
    """Orthographic camera plane through ``origin`` (index space) facing ``direction``: the 4
    coefficients of world depth in front of it, p[:3] . x + p[3] for index point x."""
    o = _vector(origin, "origin")
    m = np.asarray(matrix, dtype=np.float64).reshape(3, 3)
    w = m @ np.asarray(direction, dtype=np.float64)
    grad = m.T @ (w / np.linalg.norm(w))      # d depth / d index
    return [float(x) for x in grad] + [float(-grad @ np.asarray(o))]


def _run(extinction, emission, eye, direction, index_to_world, interpolation, subgrid, threads,
         correction, clip_start, clip_end, exact, points=None, origin=None, tolerance=DEFAULT_TOLERANCE,
         stats=None, force=None):
    extinction = _float32_array(extinction, "extinction", (3, 4))
    emission = _float32_array(emission, "emission", (4,))
    spatial = extinction.shape[:3]
    if extinction.ndim == 4 and extinction.shape[3] != 3:
        raise ValueError(f"extinction with 4 dimensions must be RGB (last axis 3), not {extinction.shape}")
    if emission.shape != spatial + (3,):
        raise ValueError(f"emission must have shape {spatial + (3,)} to match extinction, not {emission.shape}")
    if min(spatial) < 1:
        raise ValueError(f"extinction must have at least one voxel per axis, not shape {spatial}")
    view, ortho = _view(eye, direction)
    matrix = _matrix(index_to_world)
    if origin is not None and not ortho:
        raise ValueError("origin is for orthographic views (with direction); a perspective view starts at eye")
    plane = _plane(origin, view, matrix) if origin is not None else None
    if interpolation not in INTERPOLATIONS:
        raise ValueError(f"interpolation must be one of {INTERPOLATIONS}, not {interpolation!r}")
    if isinstance(subgrid, bool) or not isinstance(subgrid, (int, float, str, np.integer)) or subgrid not in SUBGRIDS:
        raise ValueError(f"subgrid must be 1, 3 or 'adaptive', not {subgrid!r}")
    subgrid = subgrid if isinstance(subgrid, str) else int(subgrid)
    tolerance = _tolerance(tolerance)
    if stats is not None and not isinstance(stats, dict):
        raise ValueError(f"stats must be a dict or None, not {type(stats).__name__}")
    if force is not None:
        force = bytes(np.asarray(force, dtype=np.uint8).reshape(-1))
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 0:
        raise ValueError(f"threads must be an integer >= 0, not {threads!r}")
    clip_start = float(clip_start)
    clip_end = float(clip_end)
    if not (math.isfinite(clip_start) and clip_start >= 0.0):
        raise ValueError(f"clip_start must be finite and >= 0, not {clip_start}")
    if not clip_end > clip_start:
        raise ValueError(f"clip_end must be greater than clip_start, not {clip_end}")
    clip_end = min(clip_end, 1.0e300)

    out_shape = spatial
    if points is not None:
        points = np.ascontiguousarray(points, dtype=np.int64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"points must have shape (k, 3), not {points.shape}")
        if points.size and (points.min(axis=0) < 0).any() or (points.max(axis=0, initial=-1) >= spatial).any():
            raise ValueError("points must be voxel indices inside the grid")
        out_shape = (points.shape[0],)

    counts = []
    code = 2 if subgrid == "adaptive" else subgrid

    def one(ext):
        color = np.empty(out_shape + (3,), np.float32)
        trans = np.empty(out_shape, np.float32)
        got = _core._build(ext, emission, color, trans, view, ortho, matrix,
                           INTERPOLATIONS.index(interpolation), code, bool(correction), int(threads),
                           clip_start, clip_end, exact, points, plane, tolerance, force)
        counts.append(got)
        return color, trans

    def record():
        global _last_stats
        if exact:
            return
        _last_stats = _stats_dict(subgrid, counts)
        if stats is not None:
            stats.clear()
            stats.update(_last_stats)

    if extinction.ndim == 3:
        out = one(extinction)
        record()
        return out
    # RGB extinction: each channel's light travels through its own medium.
    color = np.empty(out_shape + (3,), np.float32)
    trans = np.empty(out_shape + (3,), np.float32)
    for ch in range(3):
        c, t = one(np.ascontiguousarray(extinction[..., ch]))
        color[..., ch] = c[..., ch]
        trans[..., ch] = t
    record()
    return color, trans


def build(extinction, emission, *, eye=None, direction=None, index_to_world=None, interpolation="linear",
          subgrid=1, threads=0, correction=True, clip_start=0.0, clip_end=math.inf, origin=None,
          tolerance=DEFAULT_TOLERANCE, stats=None, _refine=None):
    """Build the ray-volume by wavefront propagation (the paper's method).

    Exactly one of ``eye`` (perspective, index space, anywhere) and ``direction`` (orthographic,
    camera -> scene, index space) is given.  ``interpolation`` is "linear" or "cubic" (limited, no
    overshoot); ``subgrid`` 3 makes every shell's lattice three times denser.  ``correction=False``
    gives the paper's scheme without the radial correction of the previous shell's values.
    ``clip_start`` / ``clip_end`` (world lengths from the eye) limit the part of each ray that
    counts, as Blender's camera clipping does.  Orthographic views clip only with ``origin``, a point
    of the camera plane (index space): rays then start on that plane moved by ``clip_start`` along
    the direction and end at ``clip_end``; without it they cross the whole grid.  ``extinction`` may be RGB
    (nx, ny, nz, 3); transmittance is then RGB too.

    ``subgrid="adaptive"`` runs each shell of the wavefront (perspective: the voxels at one L1
    distance from the eye's nearest voxel; orthographic: one slice) on the sub-grid's lattice where
    the medium's indicator reaches ``tolerance`` (a number >= 0; default DEFAULT_TOLERANCE), on the
    voxel lattice elsewhere: 0 refines every shell (the results of ``subgrid=3``), a large value
    none (those of ``subgrid=1``).  ``stats``, a dict, is filled with what the build did
    (``refined_fraction``: the fraction of voxels on refined shells; for adaptive builds also
    ``refined_voxels``, ``voxels``, ``refined_shells``, ``shells``); :func:`last_build_stats` gives
    the same for the last build.

    Returns ``(color, transmittance)``: float32 (nx, ny, nz, 3) and (nx, ny, nz) [or (..., 3)].
    """
    return _run(extinction, emission, eye, direction, index_to_world, interpolation, subgrid, threads,
                correction, clip_start, clip_end, False, origin=origin, tolerance=tolerance, stats=stats,
                force=_refine)


def build_exact(extinction, emission, *, eye=None, direction=None, index_to_world=None, threads=0,
                clip_start=0.0, clip_end=math.inf, points=None, origin=None):
    """The long-characteristics reference: every ray marched on its own through the trilinear
    medium (exact to about 1e-7 relative).  Same arguments and outputs as :func:`build`.

    ``points`` (k, 3 voxel indices) limits the work to those voxels (the reference is O(N^4) for
    a whole grid); the outputs are then (k, 3) and (k,).
    """
    return _run(extinction, emission, eye, direction, index_to_world, "linear", 1, threads, True,
                clip_start, clip_end, True, points, origin=origin)
