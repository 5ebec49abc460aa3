"""Quality = Auto: the interpolation, sub-grid and resolution one volume needs in one frame.

Pure logic: numbers in, a Choice out. The rule and the measurements that set its thresholds are
in docs/quality.md. Inputs are cheap to measure (a strided look at the extinction, the camera's
place and the volume's size on screen), so deciding costs a small part of the build.
"""
from dataclasses import dataclass

import numpy as np

MODES = ("AUTO", "DRAFT", "FINAL", "CUSTOM")


@dataclass(frozen=True)
class Choice:
    interpolation: str      # "linear" | "cubic"
    subgrid: int            # 1 | 3
    resolution_scale: float
    reason: str


DRAFT = Choice("linear", 1, 1.0, "Draft: linear, sub-grid 1 (fastest)")
FINAL = Choice("cubic", 3, 1.0, "Final: cubic, sub-grid 3 (most accurate)")

# Predicted C relative error of each method, a * jump ** b, by where the eye is: fitted to the
# 80th percentile of benchmarks/quality_calibration.py's errors against the exact reference
# (docs/quality.md). Cost: time relative to linear on 2 threads (docs/performance.md).
ERROR_MODEL = {
    # method: (cost, (a, b) eye inside, (a, b) eye outside)
    ("linear", 1): (1.0, (0.124, 0.66), (0.206, 0.30)),
    ("cubic", 1): (2.5, (0.0486, 0.81), (0.14, 0.78)),
    ("cubic", 3): (18.0, (0.00885, 1.29), (0.0172, 1.27)),
}
DEFAULT_TARGET_ERROR = 0.01     # C relative RMSE the default aims at
MIN_JUMP = 0.01                 # below this a medium counts as this smooth (the model's range)
# Finer than the grid (Resolution Scale 2: the same trilinear medium on a lattice twice as fine,
# halving the jump between neighbours) only where the grid then stays this small: it costs 8x.
MAX_FINE_VOXELS = 1 << 21
# Resolution scales Auto uses: a few steps, so that a camera moving a little does not resample.
SCALE_STEPS = (0.25, 0.35, 0.5, 0.7, 1.0)

SAMPLE_VOXELS = 1 << 15     # medium statistics read about this many voxels per axis pass
# An orthographic view whose rays drift less than this many voxels across the grid runs along a
# grid axis: each lattice ray then passes through lattice points only, nothing is interpolated
# between rays, and every method gives bitwise the same results (tests/core/test_accuracy.py):
# linear is the cheapest of equals.
AXIS_DRIFT_VOXELS = 1e-3


@dataclass(frozen=True)
class Medium:
    jump: float             # 99th percentile of |neighbour difference| / peak extinction
    voxel_depth: float      # largest optical depth of one voxel
    empty: bool


def medium_stats(extinction, voxel_length):
    """Sharpness and thickness of an extinction grid (nx, ny, nz) or (nx, ny, nz, 3), per world
    unit, voxel_length the voxel's largest world length. Strided so a big grid costs no more than
    SAMPLE_VOXELS voxels; the stride keeps neighbours adjacent along each axis."""
    ext = np.asarray(extinction, dtype=np.float32)
    if ext.ndim == 4:
        ext = ext.max(axis=3)
    if ext.ndim != 3:
        raise ValueError(f"extinction: expected a 3D grid, got shape {ext.shape}")
    if not np.isfinite(voxel_length) or voxel_length <= 0.0:
        raise ValueError(f"voxel_length: must be a positive finite length, got {voxel_length!r}")
    peak = float(ext.max()) if ext.size else 0.0
    if not np.isfinite(peak) or peak <= 0.0:
        return Medium(0.0, 0.0 if peak <= 0.0 else float("inf"), peak <= 0.0)
    jumps = []
    total = int(np.prod(ext.shape))
    for axis in range(3):
        if ext.shape[axis] < 2:
            continue
        # Pairs of neighbours along this axis, the other two axes strided.
        stride = max(1, int(np.sqrt(total / SAMPLE_VOXELS)))
        idx = [slice(None, None, stride)] * 3
        idx[axis] = slice(None)
        sub = ext[tuple(idx)]
        jumps.append(np.abs(np.diff(sub, axis=axis)).ravel())
    jump = float(np.percentile(np.concatenate(jumps), 99.0)) / peak if jumps else 0.0
    return Medium(jump, peak * float(voxel_length), False)


def pixels_per_voxel(voxel_length, distance, focal_pixels, orthographic_scale=None, width_pixels=None):
    """Pixels one voxel spans on screen: perspective at `distance` from the eye (focal length in
    pixels), or orthographic (`orthographic_scale` world units over `width_pixels`)."""
    if orthographic_scale is not None:
        return float(voxel_length) * float(width_pixels) / max(float(orthographic_scale), 1e-12)
    return float(voxel_length) * float(focal_pixels) / max(float(distance), 1e-12)


def view_footprint(array_to_world, shape, camera_world, orthographic, focal_pixels=None, ortho_scale=None,
                   width_pixels=None):
    """-> (pixels per voxel at the volume's nearest part, eye inside the volume's box).

    array_to_world: 4x4 voxel index -> world; camera_world: the camera's 4x4 matrix_world;
    focal_pixels: the perspective focal length in pixels (lens / sensor x image width); for an
    orthographic camera ortho_scale (world units across) and width_pixels."""
    m = np.asarray(array_to_world, dtype=np.float64)
    cam = np.asarray(camera_world, dtype=np.float64)
    voxel = float(np.linalg.norm(m[:3, :3], axis=0).max())
    eye = np.linalg.solve(m[:3, :3], cam[:3, 3] - m[:3, 3])
    hi = np.asarray(shape, dtype=np.float64) - 1.0
    inside = bool(np.all(eye >= -0.5) and np.all(eye <= hi + 0.5))
    if orthographic:
        return pixels_per_voxel(voxel, 1.0, None, ortho_scale, width_pixels), inside
    # Nearest point of the box to the eye, in world lengths (index space is not isometric).
    nearest = np.clip(eye, -0.5, hi + 0.5)
    distance = float(np.linalg.norm(m[:3, :3] @ (nearest - eye)))
    if inside or distance <= voxel:
        distance = voxel        # a voxel at the eye: as big as it gets, capped at one voxel away
    return pixels_per_voxel(voxel, distance, focal_pixels), inside


def along_a_grid_axis(array_to_world, shape, direction_world):
    """True when an orthographic view direction (world) runs along one of the grid's index axes:
    its rays drift at most AXIS_DRIFT_VOXELS voxels sideways across the whole grid."""
    m = np.asarray(array_to_world, dtype=np.float64)[:3, :3]
    d = np.linalg.solve(m, np.asarray(direction_world, dtype=np.float64)[:3])
    axis = int(np.argmax(np.abs(d)))
    if not np.all(np.isfinite(d)) or d[axis] == 0.0:
        return False
    sideways = float(np.abs(np.delete(d, axis)).max()) / abs(float(d[axis]))
    return sideways * max(int(shape[axis]) - 1, 1) <= AXIS_DRIFT_VOXELS


def _coarser_scale(ppv):
    """The coarsest step at which a voxel still covers at most half a pixel (never coarser than
    what the pixels resolve). Scaling by s makes a voxel cover ppv / s pixels."""
    for s in SCALE_STEPS:
        if ppv / s <= 0.5:
            return s
    return 1.0


def predicted_error(method, jump, eye_inside):
    _, inside, outside = ERROR_MODEL[method]
    a, b = inside if eye_inside else outside
    return a * max(float(jump), MIN_JUMP) ** b


def choose(medium, ppv, eye_inside, target_error=DEFAULT_TARGET_ERROR, voxels=None, along_axis=False):
    """-> Choice for one volume in one frame: the cheapest method and resolution whose predicted
    error meets target_error, else the most accurate within reach.

    medium: Medium (medium_stats); ppv: pixels per voxel at the volume's nearest visible part;
    eye_inside: the camera is inside the volume's box; target_error: the C relative error aimed
    at (smaller: more accurate and slower); voxels: the grid's voxel count (a finer lattice is
    considered only when given and small enough); along_axis: an orthographic view along a grid
    axis (along_a_grid_axis), where every method gives the same result."""
    if isinstance(target_error, bool) or not isinstance(target_error, (int, float)) \
            or not np.isfinite(target_error) or target_error <= 0:
        raise ValueError(f"target_error: must be a positive number, got {target_error!r}")
    base, why_scale = 1.0, ""
    if ppv < 0.5:
        base = _coarser_scale(ppv)
        why_scale = f", resolution {base:g} (a voxel covers {ppv:.2f} px)"
    if medium.empty:
        return Choice("linear", 1, base, "empty medium: linear" + why_scale)
    if along_axis:
        return Choice("linear", 1, base, "linear: orthographic view along a grid axis, where every "
                      "method gives the same result" + why_scale)
    scales = [base]
    if base == 1.0 and voxels is not None and voxels * 8 <= MAX_FINE_VOXELS:
        scales.append(2.0)

    def error(c):
        return predicted_error(c[0], min(medium.jump / c[1], 1.0), eye_inside)

    candidates = sorted(((m, s) for m in ERROR_MODEL for s in scales),
                        key=lambda c: (ERROR_MODEL[c[0]][0] * c[1] ** 3, -c[1]))
    meets = [c for c in candidates if error(c) <= target_error]
    method, scale = meets[0] if meets else min(candidates, key=error)
    if scale == 2.0:
        why_scale = ", resolution 2 (a lattice twice as fine)"
    where = "camera inside" if eye_inside else "seen from outside"
    name = {("linear", 1): "linear", ("cubic", 1): "cubic", ("cubic", 3): "cubic, sub-grid 3"}[method]
    verdict = "meets" if meets else "best reachable for"
    return Choice(method[0], method[1], scale,
                  f"{name}: jump {medium.jump:.2f}, {where}, predicted error {error((method, scale)):.1e} "
                  f"{verdict} target {target_error:g}{why_scale}")
