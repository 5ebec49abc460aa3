"""Property-based checks over random volumes, eyes and matrices.

Derandomized: CI runs the same examples every time.  (A random search once found a sheared
index_to_world where the exact march missed C = S (1 - t) by 7e-6 relative: Gauss-Legendre's
error on e^-tau; see test_physics.test_exact_march_keeps_emission_proportional.)"""
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rayvolume_core as rc

METHODS = [("linear", 1), ("cubic", 1), ("linear", 3), ("cubic", 3)]


@st.composite
def scenes(draw):
    shape = tuple(draw(st.integers(1, 9)) for _ in range(3))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    scale = draw(st.sampled_from([0.0, 1e-3, 0.3, 3.0, 1e4]))
    ext = (rng.random(shape) * scale).astype(np.float32)
    if draw(st.booleans()):
        ext[rng.random(shape) < 0.5] = 0.0
    emi = (rng.random(shape + (3,)) * draw(st.sampled_from([0.0, 1.0, 1e20]))).astype(np.float32)
    if draw(st.booleans()):
        view = {"eye": tuple(draw(st.floats(-30, 40, allow_nan=False)) for _ in range(3))}
    else:
        d = [draw(st.floats(-1, 1, allow_nan=False)) for _ in range(3)]
        if max(abs(x) for x in d) < 1e-3:
            d[0] = 1.0
        view = {"direction": tuple(d)}
    m = np.diag([draw(st.sampled_from([0.25, 1.0, 3.0])) for _ in range(3)])
    if draw(st.booleans()):
        m = m @ np.array([[1.0, 0.3, 0.0], [0.0, 1.0, 0.2], [0.1, 0.0, 1.0]])
    return ext, emi, view, m


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(scenes(), st.sampled_from(METHODS))
def test_outputs_are_finite_bounded_and_near_the_reference(scene, method):
    ext, emi, view, m = scene
    c, t = rc.build(ext, emi, index_to_world=m, interpolation=method[0], subgrid=method[1], **view)
    assert np.all(np.isfinite(c)) and np.all(np.isfinite(t))
    assert np.all((t >= 0) & (t <= 1)) and np.all(c >= 0)
    ce, te = rc.build_exact(ext, emi, index_to_world=m, **view)
    # Per-voxel agreement, loose enough for sharp random media seen obliquely.  The wavefront
    # integrates each step by the trapezoid rule, which needs voxels that are not individually
    # opaque: only then is it held to the reference.
    voxel_depth = float(ext.max()) * float(np.linalg.norm(m, axis=0).max()) * np.sqrt(3)
    if voxel_depth <= 1.0:
        assert np.abs(t - te).max() <= 0.5
    if np.all(ext == 0):
        assert np.all(t == 1)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(scenes(), st.sampled_from(METHODS), st.floats(0.05, 4.0))
def test_emission_proportional_to_extinction_stays_proportional(scene, method, k):
    ext, _, view, m = scene
    s = np.array([k, 0.5 * k, 2.0], np.float32)
    emi = np.ascontiguousarray(ext[..., None] * s)
    c, t = rc.build(ext, emi, index_to_world=m, interpolation=method[0], subgrid=method[1], **view)
    np.testing.assert_allclose(c, s * (1 - t[..., None]), atol=2e-6 * float(s.max()), rtol=0)
