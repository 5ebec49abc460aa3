"""Direct compositing: where the fog in front of a surface or of the world is composited, and when
the hull can be left out (docs/render-cost.md, "Direct compositing").

With the hull, the fog over whatever lies behind a volume is a blended surface (the hull's back
faces, C + t x behind). Any blended surface makes Eevee run its shadow update a second time per
sample. Direct compositing draws no blended surface: the meshes behind the volume composite the
fog at the point where their view ray leaves the volume's box (node_groups.clamp_to_exit), and the
world's camera rays do the same (node_groups' world composite). Both need the ray in the array's
index space, which `ray_constants` gives per frame; `screen_rect` and `is_behind` decide whether a
surface can have fog of a volume in front of it.
"""
import numpy as np


def _in_camera(points_world, camera_matrix_world):
    pts = np.asarray(points_world, dtype=np.float64)
    inv = np.linalg.inv(np.asarray(camera_matrix_world, dtype=np.float64))
    return (inv[:3, :3] @ pts.T).T + inv[:3, 3]


FULL = (-np.inf, np.inf, -np.inf, np.inf)


def screen_rect(points_world, camera_matrix_world, orthographic, clip_start):
    """The rectangle (xmin, xmax, ymin, ymax) that the points' convex hull covers on the camera's
    image plane (perspective: x / -z, y / -z; orthographic: camera x, y), FULL when a point is not
    in front of the camera (its projection is unbounded), None when all are behind it."""
    pc = _in_camera(points_world, camera_matrix_world)
    depth = -pc[:, 2]
    if orthographic:
        return (pc[:, 0].min(), pc[:, 0].max(), pc[:, 1].min(), pc[:, 1].max())
    if np.all(depth <= 0.0):
        return None
    if np.any(depth <= max(clip_start, 1e-9)):
        return FULL
    x, y = pc[:, 0] / depth, pc[:, 1] / depth
    return (x.min(), x.max(), y.min(), y.max())


def rects_overlap(a, b):
    return a is not None and b is not None and a[0] <= b[1] and b[0] <= a[1] and a[2] <= b[3] and b[2] <= a[3]


def depth_range(points_world, camera_matrix_world):
    d = -_in_camera(points_world, camera_matrix_world)[:, 2]
    return float(d.min()), float(d.max())


def is_behind(surface_points, box_points, camera_matrix_world, orthographic, clip_start):
    """Whether a view ray can meet the box (8 world-space corners) before it meets the surface
    (world-space points whose convex hull holds it: its bound-box corners): conservative, a yes
    may be a surface only beside the volume; a no is certain."""
    rs = screen_rect(surface_points, camera_matrix_world, orthographic, clip_start)
    rb = screen_rect(box_points, camera_matrix_world, orthographic, clip_start)
    if not rects_overlap(rs, rb):
        return False
    return depth_range(surface_points, camera_matrix_world)[1] > depth_range(box_points, camera_matrix_world)[0]


def ray_constants(array_to_world, camera_matrix_world, orthographic, frame_corners):
    """The per-frame constants of the exit clamp and the world composite, in array index space.

    Perspective: the eye E; a surface point p has the ray direction p - E, a world pixel the view
    direction d_w (Texture Coordinate > Generated) mapped by the inverse linear part.
    Orthographic: one direction D for every ray; a world pixel's ray starts on the camera plane at
    O + u U + v V, (u, v) its window coordinates (0 at the frame's left / bottom edge, 1 at the
    other). -> dict: k (1 perspective, 0 orthographic), eye (E, or -D: then p k - eye = D),
    world_rows (3x3, world direction -> index), direction (D or 0), origin, origin_u, origin_v.
    """
    m = np.asarray(array_to_world, dtype=np.float64)
    cam = np.asarray(camera_matrix_world, dtype=np.float64)
    lin = m[:3, :3]
    rows = np.linalg.inv(lin)
    out = {"world_rows": rows}
    zero = np.zeros(3)
    if orthographic:
        d = rows @ (-cam[:3, 2])
        d = d / np.linalg.norm(d)
        fc = np.asarray(frame_corners, dtype=np.float64)    # camera space: tr, br, bl, tl
        tr, br, bl, tl = fc
        plane = lambda v: cam[:3, :3] @ np.array([v[0], v[1], 0.0])     # noqa: E731
        origin = np.linalg.solve(lin, cam[:3, 3] + plane(bl) - m[:3, 3])
        out.update(k=0.0, eye=-d, direction=d, origin=origin,
                   origin_u=rows @ plane(br - bl), origin_v=rows @ plane(tl - bl))
    else:
        # Translations subtracted first: far from the origin this keeps the eye's fraction of a voxel.
        eye = np.linalg.solve(lin, cam[:3, 3] - m[:3, 3])
        out.update(k=1.0, eye=eye, direction=zero, origin=eye, origin_u=zero, origin_v=zero)
    return out


def exit_point(p, ray, box_hi):
    """numpy twin of node_groups.clamp_to_exit (direct on): p (index space) moved back along its
    view ray to where the ray leaves the box [0, box_hi]; p itself where it is not behind the box."""
    p = np.asarray(p, dtype=np.float64)
    d = p * ray["k"] - ray["eye"]
    d = np.where(d == 0.0, 1e-12, d)
    far = np.maximum((0.0 - p) / d, (np.asarray(box_hi, dtype=np.float64) - p) / d).min(axis=-1)
    return p + d * np.minimum(far, 0.0)[..., None]


def choose(facts):
    """-> (direct?, why not). facts: dict of what decides it (see build/compositing.py)."""
    if not facts.get("rendering"):
        return False, "the viewport shows the hull"
    for key, why in (("other_engine", "not an Eevee render"),
                     # (a baked sequence's grid size per frame is in its files, not in the state)
                     ("baked", "the ray-volumes are baked"),
                     ("film_transparent", "the film is transparent (the world is not drawn)"),
                     ("panoramic", "the camera is panoramic"),
                     ("no_world", "the scene has no world"),
                     ("slices", "overlapping volumes are drawn as slices"),
                     ("coloured", "a volume has coloured absorption")):
        if facts.get(key):
            return False, why
    if facts.get("unbuilt"):
        return False, f"volume {facts['unbuilt']} is not built"
    if facts.get("overlap"):
        return False, f"volumes {facts['overlap']} overlap on screen"
    if facts.get("unwrapped"):
        return False, f"{facts['unwrapped']} is behind a volume but not composited with it (run Set Up)"
    return True, ""
