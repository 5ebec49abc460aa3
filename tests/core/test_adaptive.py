"""subgrid="adaptive": the end points reproduce the fixed modes, every invariant of the other modes
holds where refined and unrefined shells mix, bad tolerances are named, no seam at a boundary."""
import math

import numpy as np
import pytest

import rayvolume_core as rc
from volumes import rel_rmse, sharp_volume, smooth_volume

INTERPS = ("linear", "cubic")
VIEWS = [dict(eye=(10.3, 11.6, 9.2)), dict(eye=(-15.0, 30.0, 4.0)), dict(direction=(0.3, -1.0, 0.4)),
         dict(eye=(4.2, 20.5, 7.7), clip_start=2.0, clip_end=14.0)]
VIEW_IDS = ["inside", "outside", "ortho", "clipped"]
# shells refined three at a time, then two on the voxel lattice: both transitions, many times
MIXED = (np.arange(4096) % 5 < 3).astype(np.uint8)


def mixed(ext, emi, interp, **kw):
    st = {}
    out = rc.build(ext, emi, interpolation=interp, subgrid="adaptive", _refine=MIXED, stats=st, **kw)
    if ext.size >= 100:
        assert 0.0 < st["refined_fraction"] < 1.0
    return out


def local_volume(shape=(26, 24, 22)):
    """Smooth thin fog with a sharp emitting, absorbing slab that ends inside the grid."""
    ext, emi = smooth_volume(shape)
    ext *= 0.3
    emi *= 0.3
    emi[6:9, 4:12, 3:11] += (2.0, 1.2, 0.4)
    ext[6:9, 4:12, 3:11] += 0.6
    return ext, emi


def errors(c, t, ce, te):
    return rel_rmse(c, ce), float(np.abs(t - te).max())


def fixed_errors(ext, emi, interp, ce, te, **kw):
    """The worse of sub-grid 1's and 3's errors (C relative RMSE, t max), with room for rounding."""
    e = [errors(*rc.build(ext, emi, interpolation=interp, subgrid=s, **kw), ce, te) for s in (1, 3)]
    return max(e[0][0], e[1][0]) * 1.1 + 1e-6, max(e[0][1], e[1][1]) * 1.1 + 1e-6


def check(c, t):
    assert np.all(np.isfinite(c)) and np.all(np.isfinite(t))
    assert np.all(t >= 0.0) and np.all(t <= 1.0)
    assert np.all(c >= 0.0)


@pytest.mark.parametrize("interp", INTERPS)
@pytest.mark.parametrize("view", VIEWS, ids=VIEW_IDS)
@pytest.mark.parametrize("vol", ["smooth", "sharp"])
def test_tolerance_zero_is_subgrid_3_and_a_large_one_subgrid_1_bitwise(interp, view, vol):
    ext, emi = smooth_volume() if vol == "smooth" else sharp_volume()
    for tol, sub, frac in ((0.0, 3, 1.0), (1e30, 1, 0.0), (math.inf, 1, 0.0)):
        st = {}
        a = rc.build(ext, emi, interpolation=interp, subgrid="adaptive", tolerance=tol, stats=st, **view)
        assert rc.last_build_stats() == st
        b = rc.build(ext, emi, interpolation=interp, subgrid=sub, **view)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
        assert st["refined_fraction"] == frac


@pytest.mark.parametrize("interp", INTERPS)
@pytest.mark.parametrize("view", VIEWS, ids=VIEW_IDS)
def test_mixed_shells_lie_between_the_two_modes_and_near_the_exact(interp, view):
    """Refining three shells in five must land between the plain and the sub-grid result's error
    (with room for the two being close), and take C and t across every boundary."""
    ext, emi = sharp_volume()
    ce, te = rc.build_exact(ext, emi, **view)
    e1 = rel_rmse(rc.build(ext, emi, interpolation=interp, **view)[0], ce)
    e3 = rel_rmse(rc.build(ext, emi, interpolation=interp, subgrid=3, **view)[0], ce)
    c, t = mixed(ext, emi, interp, **view)
    check(c, t)
    ea = rel_rmse(c, ce)
    assert min(e1, e3) * 0.8 <= ea <= max(e1, e3) * 1.1
    assert errors(c, t, ce, te)[1] <= fixed_errors(ext, emi, interp, ce, te, **view)[1]


@pytest.mark.parametrize("interp", INTERPS)
@pytest.mark.parametrize("view", VIEWS[:3], ids=VIEW_IDS[:3])
def test_emission_proportional_to_extinction_gives_c_equal_s_one_minus_t(interp, view):
    ext, _ = smooth_volume()
    s = np.array([2.0, 0.5, 0.125], np.float32)
    emi = np.ascontiguousarray(ext[..., None] * s)
    for c, t in (mixed(ext, emi, interp, **view),
                 rc.build(ext, emi, interpolation=interp, subgrid="adaptive", tolerance=1e-3, **view)):
        # the same bound as the fixed modes' (tests/core/test_physics.py): 6 ulps of S = 2
        np.testing.assert_allclose(c, s * (1.0 - t[..., None]), rtol=0, atol=6 * np.spacing(np.float32(2.0)))


@pytest.mark.parametrize("interp", INTERPS)
@pytest.mark.parametrize("sigma", [0.0, 1e-30, 1e30])
@pytest.mark.parametrize("psi", [0.0, 1.0, 1e30])
def test_extreme_media_stay_finite_and_bounded(interp, sigma, psi):
    shape = (7, 6, 8)
    ext = np.full(shape, sigma, np.float32)
    ext[2:5, 1:4, 3:7] *= 0.5        # an edge, so that the criterion has something to refine
    emi = np.full(shape + (3,), psi, np.float32)
    for kw in (dict(eye=(3.2, 2.6, 4.1)), dict(eye=(-5.0, 20.0, 3.0)), dict(direction=(1, 2, 3))):
        for c, t in (mixed(ext, emi, interp, **kw),
                     rc.build(ext, emi, interpolation=interp, subgrid="adaptive", **kw)):
            check(c, t)
            if sigma == 0.0:
                assert np.all(t == 1.0)


@pytest.mark.parametrize("interp", INTERPS)
@pytest.mark.parametrize("shape", [(1, 1, 1), (1, 7, 1), (5, 1, 1), (2, 1, 3)])
@pytest.mark.parametrize("view", [dict(eye=(0.0, 0.0, 0.0)), dict(eye=(0.3, 3.5, -0.2)), dict(eye=(-40.0, 2.0, 30.0)),
                                  dict(direction=(0.3, 1.0, 0.2))])
def test_degenerate_grids(interp, shape, view):
    ext = np.full(shape, 0.7, np.float32)
    ext.reshape(-1)[0] = 0.1
    emi = np.full(shape + (3,), 0.4, np.float32)
    ce, te = rc.build_exact(ext, emi, **view)
    bound = fixed_errors(ext, emi, interp, ce, te, **view)
    for tol in (0.0, 1e-3, 1e30):
        c, t = rc.build(ext, emi, interpolation=interp, subgrid="adaptive", tolerance=tol, **view)
        check(c, t)
        assert errors(c, t, ce, te)[1] <= bound[1]
    c, t = mixed(ext, emi, interp, **view)
    check(c, t)
    assert errors(c, t, ce, te)[1] <= bound[1]


@pytest.mark.parametrize("interp", INTERPS)
def test_eye_on_a_voxel_and_a_million_voxels_away(interp):
    ext, emi = local_volume()
    for view in (dict(eye=(12.0, 11.0, 10.0)), dict(eye=(-1e6, 3e5, 2e5))):
        ce, te = rc.build_exact(ext, emi, **view)
        bound = fixed_errors(ext, emi, interp, ce, te, **view)
        for c, t in (mixed(ext, emi, interp, **view),
                     rc.build(ext, emi, interpolation=interp, subgrid="adaptive", tolerance=0.05, **view)):
            check(c, t)
            e = errors(c, t, ce, te)
            assert e[0] <= bound[0] and e[1] <= bound[1]


@pytest.mark.parametrize("interp", INTERPS)
@pytest.mark.parametrize("view", VIEWS[:3], ids=VIEW_IDS[:3])
def test_results_do_not_depend_on_thread_count(interp, view):
    ext, emi = local_volume()
    for kw in (dict(_refine=MIXED), dict(tolerance=0.05)):
        a = rc.build(ext, emi, interpolation=interp, subgrid="adaptive", threads=1, **kw, **view)
        for threads in (2, 3, 4):
            b = rc.build(ext, emi, interpolation=interp, subgrid="adaptive", threads=threads, **kw, **view)
            np.testing.assert_array_equal(a[0], b[0])
            np.testing.assert_array_equal(a[1], b[1])


def test_rgb_extinction_stats_add_up_over_the_channels():
    ext, emi = local_volume()
    rgb = np.ascontiguousarray(np.stack([ext, 0.5 * ext, 2.0 * ext], -1))
    st = {}
    c, t = rc.build(rgb, emi, eye=(10.3, 11.6, 9.2), interpolation="cubic", subgrid="adaptive", tolerance=0.05,
                    stats=st)
    assert t.shape == ext.shape + (3,)
    check(c, t)
    assert st["voxels"] == 3 * ext.size and 0.0 < st["refined_fraction"] < 1.0
    for ch in range(3):
        one = rc.build(np.ascontiguousarray(rgb[..., ch]), emi, eye=(10.3, 11.6, 9.2), interpolation="cubic",
                       subgrid="adaptive", tolerance=0.05)
        np.testing.assert_array_equal(t[..., ch], one[1])


@pytest.mark.parametrize("bad", [-1.0, -1e-300, float("nan"), "0.1", None, [0.1], True])
def test_bad_tolerance_is_a_value_error_naming_it(bad):
    ext, emi = smooth_volume()
    with pytest.raises(ValueError, match="tolerance"):
        rc.build(ext, emi, eye=(1, 2, 3), subgrid="adaptive", tolerance=bad)


def test_bad_subgrid_and_stats_are_named():
    ext, emi = smooth_volume()
    for bad in ("Adaptive", 2, "3", True):
        with pytest.raises(ValueError, match="subgrid"):
            rc.build(ext, emi, eye=(1, 2, 3), subgrid=bad)
    with pytest.raises(ValueError, match="stats"):
        rc.build(ext, emi, eye=(1, 2, 3), subgrid="adaptive", stats=[])


def test_stats_of_the_fixed_modes_and_the_fraction_falls_with_the_tolerance():
    ext, emi = local_volume()
    for sub, frac in ((1, 0.0), (3, 1.0)):
        st = {}
        rc.build(ext, emi, eye=(10.3, 11.6, 9.2), subgrid=sub, stats=st)
        assert st == {"subgrid": sub, "refined_fraction": frac} == rc.last_build_stats()
    fracs = []
    for tol in (0.0, 0.003, 0.03, 0.3, 3.0, 30.0):
        st = {}
        rc.build(ext, emi, eye=(10.3, 11.6, 9.2), interpolation="cubic", subgrid="adaptive", tolerance=tol, stats=st)
        assert st["voxels"] == ext.size and 0 <= st["refined_voxels"] <= st["voxels"]
        assert 0 <= st["refined_shells"] <= st["shells"]
        fracs.append(st["refined_fraction"])
    assert fracs == sorted(fracs, reverse=True)
    assert fracs[0] == 1.0 and fracs[-1] == 0.0 and 0.0 < fracs[2] < 1.0


def test_a_constant_medium_with_the_eye_inside_refines_nothing():
    """Its only edge is the grid's face, which no ray from an eye inside crosses."""
    ext = np.full((20, 18, 22), 0.3, np.float32)
    emi = np.full((20, 18, 22, 3), 0.2, np.float32)
    st = {}
    rc.build(ext, emi, eye=(9.3, 8.6, 11.2), interpolation="cubic", subgrid="adaptive", stats=st)
    assert st["refined_fraction"] == 0.0
    rc.build(ext, emi, eye=(-9.3, 8.6, 11.2), interpolation="cubic", subgrid="adaptive", stats=st)
    assert st["refined_fraction"] > 0.0


def shell_of(shape, eye):
    idx = np.indices(shape).transpose(1, 2, 3, 0)
    return np.abs(idx - np.round(np.asarray(eye)).astype(int)).sum(-1)


@pytest.mark.parametrize("interp", INTERPS)
def test_no_seam_where_the_refined_shells_begin(interp):
    """A sharp emitting slab inside a thin smooth fog, the eye outside the far corner: the shells before the
    slab stay on the voxel lattice, the rest are refined.  Across the last unrefined shell and the
    first refined one, the error must not jump by more than the unrefined method's own error there
    (both compared with the exact reference, over the voxel pairs across that boundary)."""
    shape = (26, 24, 22)
    ext, emi = local_volume(shape)
    eye = (27.1, 20.2, 18.3)                     # beyond the far corner: the slab from shell 35 on
    st = {}
    c, t = rc.build(ext, emi, eye=eye, interpolation=interp, subgrid="adaptive", tolerance=0.05, stats=st)
    assert 0.0 < st["refined_fraction"] < 0.95
    c1, t1 = rc.build(ext, emi, eye=eye, interpolation=interp)
    ce, te = rc.build_exact(ext, emi, eye=eye)
    n = shell_of(shape, eye)
    # the first refined shell: the first where the result leaves the voxel lattice's (beyond
    # rounding: linear's plain build runs in slab order, its unrefined shells here shell by shell)
    first = min(k for k in range(n.max() + 1) if not np.allclose(c[n == k], c1[n == k], rtol=1e-5, atol=1e-7))
    assert 30 <= first <= 38
    lum, lume, lum1 = c.sum(-1), ce.sum(-1), c1.sum(-1)
    jumps_c, jumps_t, own_c, own_t = [], [], [], []
    for ax in range(3):
        sl_a = [slice(None)] * 3
        sl_b = [slice(None)] * 3
        sl_a[ax], sl_b[ax] = slice(0, -1), slice(1, None)
        a, b = tuple(sl_a), tuple(sl_b)
        for p, q in ((a, b), (b, a)):
            pair = (n[p] == first - 1) & (n[q] == first)
            jumps_c.append(((lum[q] - lume[q]) - (lum[p] - lume[p]))[pair])
            jumps_t.append(((t[q] - te[q]) - (t[p] - te[p]))[pair])
            own_c.append(np.maximum(abs(lum1[q] - lume[q]), abs(lum1[p] - lume[p]))[pair])
            own_t.append(np.maximum(abs(t1[q] - te[q]), abs(t1[p] - te[p]))[pair])
    jc, jt, oc, ot = (np.concatenate(x) for x in (jumps_c, jumps_t, own_c, own_t))
    assert len(jc) > 50
    assert np.sqrt((jc**2).mean()) <= np.sqrt((oc**2).mean())
    assert np.sqrt((jt**2).mean()) <= np.sqrt((ot**2).mean())
    # and the refined shells then come within issue 20's 1.5x of the sub-grid's error there (what
    # is left is the lead-in's own error, carried in), well below the voxel lattice's
    c3, _ = rc.build(ext, emi, eye=eye, interpolation=interp, subgrid=3)
    far = n >= first
    ea, e3, e1 = (rel_rmse(x[far], ce[far]) for x in (c, c3, c1))
    assert ea <= 1.5 * e3 and ea <= 0.5 * e1
