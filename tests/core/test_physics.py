"""Invariants and analytic solutions that every method must reproduce."""
import numpy as np
import pytest

import rayvolume_core as rc
from volumes import METHODS, smooth_volume

ANISO = np.diag([0.5, 1.0, 2.0])
SHEAR = np.array([[1.0, 0.2, 0.0], [0.0, 0.8, 0.3], [0.1, 0.0, 1.1]])


def distances(shape, eye, m=None):
    idx = np.indices(shape).transpose(1, 2, 3, 0).astype(np.float64) - np.asarray(eye)
    if m is not None:
        idx = idx @ np.asarray(m).T
    return np.linalg.norm(idx, axis=-1)


@pytest.mark.parametrize("interp, sub", METHODS)
@pytest.mark.parametrize("view", [("eye", (10.3, 11.6, 9.2)), ("eye", (-15.0, 30.0, 4.0)), ("direction", (0.3, -1.0, 0.4))])
def test_emission_proportional_to_extinction_gives_c_equal_s_one_minus_t(interp, sub, view):
    ext, _ = smooth_volume()
    s = np.array([2.0, 0.5, 0.125], np.float32)
    emi = np.ascontiguousarray(ext[..., None] * s)
    c, t = rc.build(ext, emi, interpolation=interp, subgrid=sub, **{view[0]: view[1]})
    # float rounding only, accumulated over the shells: measured 4.8e-7 (linear) to 1.07e-6
    # (sub-grid + cubic), i.e. up to 4.5 ulps of S = 2; the bound is 6 ulps
    np.testing.assert_allclose(c, s * (1.0 - t[..., None]), rtol=0, atol=6 * np.spacing(np.float32(2.0)))


@pytest.mark.parametrize("interp, sub", METHODS)
@pytest.mark.parametrize("m", [None, ANISO, SHEAR], ids=["identity", "anisotropic", "sheared"])
def test_homogeneous_medium_matches_exp_minus_sigma_l_with_eye_inside(interp, sub, m):
    shape, sigma, eye = (20, 18, 22), 0.15, (9.3, 8.6, 11.2)
    ext = np.full(shape, sigma, np.float32)
    emi = np.zeros(shape + (3,), np.float32)
    _, t = rc.build(ext, emi, eye=eye, index_to_world=m, interpolation=interp, subgrid=sub)
    expected = np.exp(-sigma * distances(shape, eye, m))
    assert np.abs(t - expected).max() < 1e-3


@pytest.mark.parametrize("sub", [1, 3])
def test_paper_scheme_without_radial_correction_overcounts_depth(sub):
    """The uncorrected scheme (kept for the benchmark) is the one that misses exp(-sigma L)."""
    shape, sigma, eye = (20, 18, 22), 0.15, (9.3, 8.6, 11.2)
    ext = np.full(shape, sigma, np.float32)
    emi = np.zeros(shape + (3,), np.float32)
    _, t = rc.build(ext, emi, eye=eye, correction=False, subgrid=sub)
    expected = np.exp(-sigma * distances(shape, eye))
    assert (expected - t).max() > 2e-3          # too dark: depth over-counted
    assert (t - expected).max() < 1e-4          # never too bright


@pytest.mark.parametrize("interp, sub", METHODS + [("exact", 0)])
def test_zero_extinction_with_eye_inside_gives_t_one_and_c_emission_times_length(interp, sub):
    shape, eye = (10, 12, 9), (4.2, 5.9, 3.3)
    ext = np.zeros(shape, np.float32)
    emi = np.zeros(shape + (3,), np.float32)
    emi[...] = (0.5, 1.0, 2.0)
    if interp == "exact":
        c, t = rc.build_exact(ext, emi, eye=eye)
    else:
        c, t = rc.build(ext, emi, eye=eye, interpolation=interp, subgrid=sub)
    assert np.all(t == 1.0)
    length = distances(shape, eye)
    np.testing.assert_allclose(c, length[..., None] * [0.5, 1.0, 2.0], rtol=2e-5, atol=1e-6)


@pytest.mark.parametrize("interp, sub, bound", [("linear", 1, 0.15), ("cubic", 1, 0.125), ("linear", 3, 0.021),
                                                ("cubic", 3, 0.016)])
def test_zero_extinction_with_eye_outside_emits_along_the_path_inside_the_grid(interp, sub, bound):
    """Path lengths through the box have ridges where the entry face changes: the hardest case
    for interpolation, so the bound is per method (measured x1.5)."""
    shape, eye = (10, 12, 9), (-30.0, 2.0, 50.0)
    ext = np.zeros(shape, np.float32)
    emi = np.zeros(shape + (3,), np.float32)
    emi[...] = (0.5, 1.0, 2.0)
    c, t = rc.build(ext, emi, eye=eye, interpolation=interp, subgrid=sub)
    ce, te = rc.build_exact(ext, emi, eye=eye)
    assert np.all(t == 1.0) and np.all(te == 1.0)
    err = np.sqrt(((c - ce) ** 2).mean()) / np.sqrt((ce**2).mean())
    assert err < bound


def test_exact_reference_matches_analytic_ramp():
    """Along an axis the trilinear medium of a linear ramp is linear: tau has a closed form."""
    shape = (30, 3, 3)
    x = np.arange(30, dtype=np.float64)
    ext = np.broadcast_to((0.01 + 0.02 * x)[:, None, None], shape).astype(np.float32)
    emi = np.zeros(shape + (3,), np.float32)
    _, t = rc.build_exact(ext, emi, eye=(0.0, 1.0, 1.0))
    tau = 0.01 * x + 0.01 * x**2
    np.testing.assert_allclose(t[:, 1, 1], np.exp(-tau), rtol=2e-6)


def test_exact_reference_of_emitting_homogeneous_box():
    """Homogeneous emitting medium: C = psi/sigma (1 - exp(-sigma L))."""
    shape, sigma = (16, 16, 16), 0.4
    ext = np.full(shape, sigma, np.float32)
    emi = np.full(shape + (3,), 0.8, np.float32)
    eye = (7.3, 8.1, 7.7)
    c, t = rc.build_exact(ext, emi, eye=eye)
    length = distances(shape, eye)
    np.testing.assert_allclose(t, np.exp(-sigma * length), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(c[..., 0], 2.0 * (1 - np.exp(-sigma * length)), rtol=1e-5, atol=1e-6)


def test_results_do_not_depend_on_thread_count():
    """Two threads take their own paths (shell rows from either end, the sub-grid's rows claimed
    from both ends of each shell's list), three the shared ones: all must give the one-thread
    result bitwise."""
    ext, emi = smooth_volume()
    for interp, sub in METHODS:
        a = rc.build(ext, emi, eye=(10.3, 11.6, 9.2), interpolation=interp, subgrid=sub, threads=1)
        for threads in (2, 3):
            b = rc.build(ext, emi, eye=(10.3, 11.6, 9.2), interpolation=interp, subgrid=sub, threads=threads)
            np.testing.assert_array_equal(a[0], b[0])
            np.testing.assert_array_equal(a[1], b[1])


def test_builds_from_two_python_threads_at_once_agree():
    """The GIL is released during a build, so two Python threads can build at once: one takes the
    kept working arrays, the other private ones (and the sub-grid stages its voxels in whichever it
    has). Every result must equal the same build done alone."""
    import threading

    ext, emi = smooth_volume()
    eyes = [(10.3, 11.6, 9.2), (-6.0, 4.5, 30.0)]
    jobs = [(eye, interp, sub) for eye in eyes for interp, sub in METHODS]
    alone = {job: rc.build(ext, emi, eye=job[0], interpolation=job[1], subgrid=job[2], threads=1) for job in jobs}
    got, errors = {}, []
    start = threading.Barrier(2)

    def run(part):
        try:
            start.wait()
            for _ in range(2):
                for job in part:
                    got[job] = rc.build(ext, emi, eye=job[0], interpolation=job[1], subgrid=job[2], threads=1)
        except Exception as exc:   # (reported below: an exception in a thread would be lost)
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(jobs[k::2],)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert set(got) == set(jobs)
    for job in jobs:
        np.testing.assert_array_equal(got[job][0], alone[job][0])
        np.testing.assert_array_equal(got[job][1], alone[job][1])


def test_exact_march_keeps_emission_proportional():
    """Sparse random media seen through a sheared index_to_world, eye on a voxel centre: the exact
    march's quadrature once missed C = S (1 - t) by up to 7e-6 (3.4e-6 relative)."""
    m = np.array([[0.25, 0.075, 0], [0, 0.25, 0.05], [0.025, 0, 0.25]])
    s = np.array([1, 0.5, 2], np.float32)
    for seed in (4, 26, 6):
        rng = np.random.default_rng(seed)
        ext = (rng.uniform(0, 3, (5, 6, 4)) * (rng.uniform(size=(5, 6, 4)) < 0.5)).astype(np.float32)
        emi = np.ascontiguousarray(ext[..., None] * s)
        for c, t in (rc.build_exact(ext, emi, eye=(0.0, 0.0, 0.0), index_to_world=m),
                     rc.build(ext, emi, eye=(0.0, 0.0, 0.0), index_to_world=m, interpolation="cubic")):
            np.testing.assert_allclose(c, s * (1 - t[..., None]), atol=5e-7 * float(s.max()), rtol=0)


@pytest.mark.parametrize("interp, sub", METHODS)
@pytest.mark.parametrize("view", [("direction", (1.0, 0.0, 6.4153e-07)), ("direction", (1.0, 0.0, 1e-3)),
                                  ("eye", (-40.0, 0.0, 0.999999))])
def test_proportional_emission_survives_dense_voxels_next_to_empty_ones(interp, sub, view):
    """Found by the property test: an optical depth of ~1500 per voxel beside empty voxels, seen
    nearly along the grid axis, interpolates the previous slice with a weight within 1e-6 of 1; a
    lerp from the dense corner cancelled and lost the ratio of emission to extinction (C was 11% off
    S (1 - t) in two channels). The medium is now a sum of non-negative terms."""
    ext = np.zeros((5, 1, 2), np.float32)
    ext[:, 0, 0] = [6369.6167, 409.73523, 8132.702, 6066.358, 0.0]
    ext[3, 0, 1] = 7294.966
    s = np.array([1.5, 0.75, 2.0], np.float32)
    emi = np.ascontiguousarray(ext[..., None] * s)
    c, t = rc.build(ext, emi, index_to_world=np.eye(3) * 0.25, interpolation=interp, subgrid=sub,
                    **{view[0]: view[1]})
    np.testing.assert_allclose(c, s * (1.0 - t[..., None]), rtol=0, atol=2e-6 * float(s.max()))
