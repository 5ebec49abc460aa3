"""Direct compositing's geometry (addon/logic/compositing.py) against brute force, on plain CPython:
the exit clamp that the composite group computes, its per-frame ray constants for both camera
kinds, the screen-rectangle test that decides which surfaces need it, and the choice."""
import numpy as np
import pytest

from addon.logic import compositing


def _look_at(eye, target, roll=0.0):
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    up = np.cross(back, right)
    c, s = np.cos(roll), np.sin(roll)
    right, up = c * right + s * up, -s * right + c * up
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, up, back, eye
    return m


A2W = np.array([[0.1, 0.02, 0.0, -1.3], [0.0, 0.12, 0.03, 0.4], [0.01, 0.0, 0.08, 0.2], [0, 0, 0, 1]])
SHAPE_HI = np.array([23.0, 17.0, 29.0])
FRAME = [(0.8, 0.45, -1.0), (0.8, -0.45, -1.0), (-0.8, -0.45, -1.0), (-0.8, 0.45, -1.0)]   # tr br bl tl


def _exit_by_marching(origin, direction, hi, steps=200000):
    """The last point of the ray (origin + s direction, s >= 0) inside the box, by marching."""
    s = np.linspace(0.0, 400.0, steps)
    pts = origin[None, :] + s[:, None] * direction[None, :]
    inside = np.all((pts >= 0.0) & (pts <= hi), axis=1)
    return pts[np.nonzero(inside)[0][-1]] if inside.any() else None


@pytest.mark.parametrize("ortho", [False, True])
def test_points_behind_the_box_move_back_to_where_their_view_ray_leaves_it(ortho):
    cam = _look_at((3.0, -4.0, 2.5), (0.0, 1.2, 1.4), roll=0.3)
    ray = compositing.ray_constants(A2W, cam, ortho, FRAME)
    rng = np.random.default_rng(3)
    eye = ray["eye"]
    checked = 0
    for _ in range(400):
        target = rng.uniform(-5.0, 35.0, 3)         # index space: inside, beside and behind the box
        p = compositing.exit_point(target, ray, SHAPE_HI)
        d = target * ray["k"] - eye
        if ortho:
            start = target - d * 300.0              # a point of the ray well in front of the box
        else:
            start = eye
        ref = _exit_by_marching(start, d / np.linalg.norm(d), SHAPE_HI)
        inside = np.all((target >= 0) & (target <= SHAPE_HI))
        s_target = np.dot(target - start, d) / np.dot(d, d)
        behind = ref is not None and np.dot(ref - start, d) / np.dot(d, d) < s_target and not inside
        if behind:
            assert np.linalg.norm(p - ref) < 0.01, (target, p, ref)
            checked += 1
        else:   # inside the box, in front of it, or its ray misses it: unchanged or outside the box
            if inside:
                np.testing.assert_allclose(p, target, atol=1e-9)
            else:
                assert not np.all((p >= -1e-6) & (p <= SHAPE_HI + 1e-6)) or ref is not None
    assert checked > 40


def test_axis_aligned_orthographic_rays_do_not_divide_by_zero():
    ray = {"k": 0.0, "eye": np.array([-0.0, -0.0, 1.0])}    # looking down -z: d = (0, 0, -1)
    p = compositing.exit_point([5.0, 6.0, -10.0], ray, SHAPE_HI)
    np.testing.assert_allclose(p, [5.0, 6.0, 0.0], atol=1e-6)
    beside = compositing.exit_point([-5.0, 6.0, -10.0], ray, SHAPE_HI)
    assert not (0.0 <= beside[0] <= SHAPE_HI[0])            # beside the box: stays outside it


def test_world_ray_constants_give_each_pixel_its_camera_ray():
    """Perspective: the eye and the world-direction rows; orthographic: the pixel's point on the
    camera plane from its window coordinates, one direction."""
    cam = _look_at((3.0, -4.0, 2.5), (0.0, 1.2, 1.4), roll=0.3)
    inv = np.linalg.inv(A2W)
    to_index = lambda x: inv[:3, :3] @ x + inv[:3, 3]       # noqa: E731
    ray = compositing.ray_constants(A2W, cam, False, FRAME)
    np.testing.assert_allclose(ray["eye"], to_index(cam[:3, 3]), atol=1e-9)
    wd = np.array([0.3, 0.9, -0.2])
    np.testing.assert_allclose(ray["world_rows"] @ wd, inv[:3, :3] @ wd, atol=1e-12)
    ortho = compositing.ray_constants(A2W, cam, True, FRAME)
    for u, v in ((0.0, 0.0), (1.0, 1.0), (0.25, 0.7)):
        local = np.array([-0.8 + 1.6 * u, -0.45 + 0.9 * v, 0.0])
        world = cam[:3, :3] @ local + cam[:3, 3]
        got = ortho["origin"] + ortho["origin_u"] * u + ortho["origin_v"] * v
        np.testing.assert_allclose(got, to_index(world), atol=1e-9)
    fwd = inv[:3, :3] @ (-cam[:3, 2])
    np.testing.assert_allclose(ortho["direction"], fwd / np.linalg.norm(fwd), atol=1e-12)
    np.testing.assert_allclose(-ortho["eye"], ortho["direction"])


def _box(lo, hi):
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], float)


def test_behind_is_a_surface_the_box_can_cover_and_nothing_else():
    cam = _look_at((0.0, -10.0, 0.0), (0.0, 0.0, 0.0))
    box = _box((-1, -1, -1), (1, 1, 1))
    assert compositing.is_behind(_box((-0.5, 5, -0.5), (0.5, 6, 0.5)), box, cam, False, 0.1)      # behind
    assert not compositing.is_behind(_box((-0.5, -6, -0.5), (0.5, -5, 0.5)), box, cam, False, 0.1)  # in front
    assert not compositing.is_behind(_box((4, 5, -0.5), (5, 6, 0.5)), box, cam, False, 0.1)    # beside
    assert compositing.is_behind(_box((-20, 30, -20), (20, 31, 20)), box, cam, False, 0.1)     # a wall
    # A point behind the camera makes the rectangle unbounded: the ground under the camera.
    assert compositing.screen_rect(_box((-50, -50, -2), (50, 50, -2)), cam, False, 0.1) == compositing.FULL
    assert compositing.screen_rect(_box((-1, -20, -1), (1, -15, 1)), cam, False, 0.1) is None
    # Orthographic: rectangles on the camera plane, whatever the depth.
    assert compositing.is_behind(_box((0.5, 40, 0.5), (0.9, 41, 0.9)), box, cam, True, 0.1)
    assert not compositing.is_behind(_box((1.5, 40, 0.5), (1.9, 41, 0.9)), box, cam, True, 0.1)


def test_choose_says_why_the_hull_stays():
    ok = {"rendering": True}
    assert compositing.choose(ok) == (True, "")
    assert compositing.choose({"rendering": False})[0] is False
    for key in ("other_engine", "baked", "film_transparent", "panoramic", "no_world", "slices", "coloured"):
        direct, why = compositing.choose(dict(ok, **{key: True}))
        assert not direct and why
    direct, why = compositing.choose(dict(ok, unwrapped="'Wall'"))
    assert not direct and "'Wall'" in why
    direct, why = compositing.choose(dict(ok, overlap="'A' and 'B'"))
    assert not direct and "'A' and 'B'" in why
