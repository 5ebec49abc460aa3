"""Camera <-> voxel-index maths, in double precision.

Blender stores matrices in single precision; a scene far from the origin (10^5 units) loses
millimetres there, so every product and inverse here is done in float64 from the stored values.
"""
import numpy as np


def as_matrix(m):
    """Any 4x4 (mathutils.Matrix, nested lists, ndarray) -> float64 ndarray."""
    return np.array([[float(m[r][c]) for c in range(4)] for r in range(4)], dtype=np.float64)


def translation(offset):
    t = np.eye(4)
    t[:3, 3] = np.asarray(offset, dtype=np.float64)
    return t


def array_to_world(object_matrix_world, grid_matrix_object, origin_ijk):
    """4x4 map from array index (a,b,c) to world; array index 0 is grid index origin_ijk.

    grid_matrix_object maps grid (voxel) index -> object space, voxel centre at the integer index
    (OpenVDB's convention, which Blender's matrix_object follows).
    """
    return as_matrix(object_matrix_world) @ as_matrix(grid_matrix_object) @ translation(origin_ijk)


def density_scale(object_matrix_world, object_space=True):
    """Blender's factor on a volume's density and emission for its object's scale (docs/method.md,
    "Object transforms"): Cycles (object_volume_density) and Eevee (BKE_volume_density_scale)
    multiply every volume closure by 1 / |M (1,1,1)/sqrt 3|, M the object's linear part, so a
    uniformly scaled volume keeps its optical depth. Volumes in world space are not scaled."""
    if not object_space:
        return 1.0
    m = as_matrix(object_matrix_world)[:3, :3]
    length = float(np.linalg.norm(m @ np.full(3, 1.0 / np.sqrt(3.0))))
    return 1.0 / length if length > 0.0 else 1.0


def view_in_index_space(array_to_world_m, camera_matrix_world, orthographic):
    """Core view arguments: {'eye': ...} or {'direction': ..., 'origin': ...}, plus 'index_to_world'.

    The eye (perspective) is the camera origin mapped to array index space; the orthographic
    direction is the camera's -Z axis mapped by the inverse linear part (camera -> scene), and its
    origin the camera's position in index space (a point of the camera plane).
    """
    m = np.asarray(array_to_world_m, dtype=np.float64)
    cam = as_matrix(camera_matrix_world) if not isinstance(camera_matrix_world, np.ndarray) \
        else np.asarray(camera_matrix_world, dtype=np.float64)
    inv = np.linalg.inv(m)
    out = {"index_to_world": m[:3, :3].copy()}
    if orthographic:
        forward = -cam[:3, 2]
        d = inv[:3, :3] @ forward
        out["direction"] = d / np.linalg.norm(d)
        # The camera's own position: its rays start on the plane through it (moved by clip_start).
        out["origin"] = np.linalg.solve(m[:3, :3], cam[:3, 3] - m[:3, 3])
    else:
        # Subtract the translations before the inverse linear map: at 10^5 units from the origin
        # this keeps full precision in the eye's fractional voxel position.
        rel = cam[:3, 3] - m[:3, 3]
        out["eye"] = np.linalg.solve(m[:3, :3], rel)
    return out


def hull_corners(shape, array_to_object_m):
    """The 8 corners of the box through the outer voxel centres, in the volume's object space."""
    nx, ny, nz = shape
    pts = np.array([[x, y, z, 1.0] for z in (0, nz - 1) for y in (0, ny - 1) for x in (0, nx - 1)])
    return (np.asarray(array_to_object_m) @ pts.T).T[:, :3]


# Faces of the corner box above (vertex order x fastest, then y, then z), outward winding.
HULL_FACES = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]


def world_bounds(corners_world):
    c = np.asarray(corners_world)
    return c.min(axis=0), c.max(axis=0)


def boxes_overlap(a_min, a_max, b_min, b_max):
    return bool(np.all(np.asarray(a_min) <= b_max) and np.all(np.asarray(b_min) <= a_max))
