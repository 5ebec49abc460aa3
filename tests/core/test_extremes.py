"""Numerical stability at the extremes: outputs always finite, t in [0, 1], C >= 0."""
import numpy as np
import pytest

import rayvolume_core as rc
from volumes import METHODS

ALL = METHODS + [("exact", 0)]


def run(method, ext, emi, **kw):
    interp, sub = method
    if interp == "exact":
        return rc.build_exact(ext, emi, **kw)
    return rc.build(ext, emi, interpolation=interp, subgrid=sub, **kw)


def check(c, t):
    assert np.all(np.isfinite(c)) and np.all(np.isfinite(t))
    assert np.all(t >= 0.0) and np.all(t <= 1.0)
    assert np.all(c >= 0.0)


@pytest.mark.parametrize("method", ALL)
@pytest.mark.parametrize("sigma", [0.0, 1e-30, 1e-3, 1e30, 3e38])
@pytest.mark.parametrize("psi", [0.0, 1.0, 1e30])
def test_extreme_media_stay_finite_and_bounded(method, sigma, psi):
    shape = (7, 6, 8)
    ext = np.full(shape, sigma, np.float32)
    emi = np.full(shape + (3,), psi, np.float32)
    for kw in (dict(eye=(3.2, 2.6, 4.1)), dict(eye=(-5.0, 20.0, 3.0)), dict(direction=(1, 2, 3))):
        c, t = run(method, ext, emi, **kw)
        check(c, t)
        if sigma >= 1e30:
            # an opaque medium: past the first voxel nothing shows through, and C tends to psi/sigma
            assert t.max() < 1e-6 or kw.get("eye") == (3.2, 2.6, 4.1)
            assert c.max() <= max(psi / sigma * 1.01, 1e-30) + 1e-6
        if sigma == 0.0:
            assert np.all(t == 1.0)


@pytest.mark.parametrize("method", ALL)
def test_dense_medium_with_eye_inside_is_opaque_beyond_the_eye_voxel(method):
    shape = (9, 9, 9)
    ext = np.full(shape, 1e30, np.float32)
    emi = np.full(shape + (3,), 5e29, np.float32)
    c, t = run(method, ext, emi, eye=(4.2, 4.1, 3.9))
    check(c, t)
    far = np.ones(shape, bool)
    far[3:6, 3:6, 3:6] = False
    assert t[far].max() < 1e-6
    np.testing.assert_allclose(c[far], 0.5, rtol=1e-3)


@pytest.mark.parametrize("method", ALL)
@pytest.mark.parametrize("shape", [(1, 1, 1), (1, 7, 1), (5, 1, 1), (1, 1, 9), (2, 1, 3)])
@pytest.mark.parametrize("view", [dict(eye=(0.0, 0.0, 0.0)), dict(eye=(0.3, 3.5, -0.2)), dict(eye=(-40.0, 2.0, 30.0)),
                                  dict(direction=(0.3, 1.0, 0.2)), dict(direction=(0.0, 0.0, -1.0))])
def test_degenerate_grids(method, shape, view):
    ext = np.full(shape, 0.7, np.float32)
    emi = np.full(shape + (3,), 0.4, np.float32)
    c, t = run(method, ext, emi, **view)
    check(c, t)
    ce, te = rc.build_exact(ext, emi, **view)
    assert np.abs(t - te).max() < 0.12
    assert np.abs(c - ce).max() < 0.12


@pytest.mark.parametrize("eye", [(1e6, 3.0, 4.0), (-1e6, -1e6, 1e6), (5.0, 1e7, 5.0), (1e11, 0.0, 0.0), (-1e11, 2.0, 2.0)])
def test_eye_far_away(eye):
    """Geometry stays precise a million voxels away: the exact perspective result tends to the
    orthographic one, and every method stays close to the exact result."""
    shape = (8, 9, 10)
    rng = np.random.default_rng(1)
    ext = rng.uniform(0, 0.3, shape).astype(np.float32)
    emi = rng.uniform(0, 0.2, shape + (3,)).astype(np.float32)
    ce, te = rc.build_exact(ext, emi, eye=eye)
    co, to = rc.build_exact(ext, emi, direction=-np.asarray(eye))
    check(ce, te)
    assert np.abs(te - to).max() < 1e-4 and np.abs(ce - co).max() < 1e-4
    for method in METHODS:
        c, t = run(method, ext, emi, eye=eye)
        check(c, t)
        assert np.abs(t - te).max() < 0.2       # white-noise medium: the worst case for diffusion
        assert np.sqrt(((c - ce) ** 2).mean() / (ce**2).mean()) < 0.3


@pytest.mark.parametrize("method", ALL)
def test_eye_on_voxel_centre_edges_and_faces(method):
    shape = (6, 7, 8)
    ext = np.full(shape, 0.2, np.float32)
    emi = np.full(shape + (3,), 0.1, np.float32)
    for eye in [(2.0, 3.0, 4.0), (2.5, 3.0, 4.0), (2.5, 3.5, 4.5), (0.0, 0.0, 0.0), (-0.5, 3.0, 4.0),
                (5.0, 6.0, 7.0), (6.0, 7.0, 8.0)]:
        c, t = run(method, ext, emi, eye=eye)
        check(c, t)
        v = tuple(int(round(x)) for x in eye)
        if all(0 <= v[a] < shape[a] for a in range(3)) and all(float(x).is_integer() for x in eye):
            assert t[v] == 1.0 and np.all(c[v] == 0.0)


@pytest.mark.parametrize("method", METHODS)
def test_hdr_emission_keeps_relative_precision(method):
    shape = (10, 10, 10)
    ext = np.full(shape, 0.1, np.float32)
    emi = np.full(shape + (3,), 1e25, np.float32)
    c, t = run(method, ext, emi, eye=(4.3, 5.2, 4.8))
    ce, te = rc.build_exact(ext, emi, eye=(4.3, 5.2, 4.8))
    np.testing.assert_allclose(c, ce, rtol=2e-3)


def test_huge_world_scale_clamps_to_float_max_instead_of_overflowing():
    shape = (4, 4, 4)
    ext = np.zeros(shape, np.float32)
    emi = np.full(shape + (3,), 1e30, np.float32)
    for interp, sub in METHODS:
        c, t = rc.build(ext, emi, eye=(-2, -2, -2), index_to_world=np.eye(3) * 1e12, interpolation=interp, subgrid=sub)
        check(c, t)
        assert c.max() == np.finfo(np.float32).max


@pytest.mark.parametrize("method", METHODS)
def test_a_build_sees_nothing_of_the_previous_one(method):
    """Working arrays are reused between builds (and the linear build fills them slab by slab as
    it goes): nothing of an earlier, dense build may leak into an empty one."""
    for prev_shape, shape, eye in [((9, 9, 9), (7, 6, 8), (3.2, 2.6, 4.1)), ((7, 6, 8), (7, 6, 8), (-5.0, 20.0, 3.0)),
                                   ((12, 5, 9), (8, 9, 10), (0.0, 0.0, 0.0)), ((8, 9, 10), (6, 7, 5), (5.5, 3.5, 2.5))]:
        rc.build_exact(np.full(prev_shape, 3e38, np.float32), np.full(prev_shape + (3,), 1e30, np.float32),
                       direction=(1, 2, 3))
        rc.build(np.full(prev_shape, 2.0, np.float32), np.full(prev_shape + (3,), 5.0, np.float32), eye=eye,
                 interpolation=method[0], subgrid=method[1])
        c, t = run(method, np.zeros(shape, np.float32), np.zeros(shape + (3,), np.float32), eye=eye)
        assert np.all(t == 1.0) and np.all(c == 0.0)
