"""Every method against the long-characteristics reference.

The bounds are the errors measured on these volumes (see the table printed by
``python -m rayvolume_core.bench``) with a 1.5x margin: relative RMSE of C, max |t - t_exact|.
"""
import numpy as np
import pytest

import rayvolume_core as rc
from volumes import METHODS, rel_rmse, sharp_volume, smooth_volume

N = (24, 22, 20)
ROTATED = np.array([[0.8, -0.3, 0.1], [0.35, 0.9, 0.0], [0.05, 0.1, 1.2]])
MATRICES = {"identity": None, "anisotropic": np.diag([0.5, 1.0, 2.0]), "rotated": ROTATED}
INSIDE = {"inside": (10.3, 11.6, 9.2), "on_voxel": (12.0, 10.0, 9.0), "on_face": (11.5, 10.5, 9.5)}
OUTSIDE = {"side": (-8.0, 10.3, 9.7), "edge": (-9.0, -7.0, 9.4), "corner": (-20.0, -17.0, -25.0),
           "far": (1e6, -7e5, 3e5)}
DIRECTIONS = {"ortho_x": (1, 0.3, 0.2), "ortho_y": (-0.4, 1, 0.7), "ortho_z": (0.2, -0.1, -1)}

# (C relative RMSE, max t error) per method: linear, cubic, subgrid-linear, subgrid-cubic
BOUNDS = {
    ("smooth", "inside"): [(2.3e-2, 6.6e-2), (1.4e-2, 5.4e-2), (2.7e-3, 1.2e-2), (1.2e-3, 1.1e-2)],
    ("smooth", "outside"): [(0.18, 0.35), (0.093, 0.095), (0.04, 0.05), (6.5e-3, 1.1e-2)],
    ("smooth", "ortho"): [(0.09, 0.17), (0.09, 0.056), (0.029, 0.039), (8.1e-3, 0.02)],
    ("sharp", "inside"): [(0.23, 0.1), (0.17, 0.063), (0.027, 0.017), (0.013, 0.018)],
    ("sharp", "outside"): [(0.74, 0.54), (0.57, 0.6), (0.23, 0.27), (0.13, 0.11)],
    ("sharp", "ortho"): [(0.47, 0.66), (0.39, 0.63), (0.14, 0.27), (0.11, 0.23)],
}
VOLUMES = {"smooth": smooth_volume(N), "sharp": sharp_volume(N)}


def cases():
    for vol in VOLUMES:
        for mname in MATRICES:
            for group, views in (("inside", INSIDE), ("outside", OUTSIDE), ("ortho", DIRECTIONS)):
                for vname, view in views.items():
                    if mname != "identity" and vname in ("on_voxel", "on_face", "edge"):
                        continue
                    yield pytest.param(vol, mname, group, view, id=f"{vol}-{mname}-{vname}")


def errors(vol, mname, group, view):
    ext, emi = VOLUMES[vol]
    key = "direction" if group == "ortho" else "eye"
    kw = {key: view, "index_to_world": MATRICES[mname]}
    ce, te = rc.build_exact(ext, emi, **kw)
    out = []
    for interp, sub in METHODS:
        c, t = rc.build(ext, emi, interpolation=interp, subgrid=sub, **kw)
        out.append((rel_rmse(c, ce), float(np.abs(t - te).max())))
    return out


@pytest.mark.parametrize("vol, mname, group, view", list(cases()))
def test_every_method_within_its_measured_bound(vol, mname, group, view):
    errs = errors(vol, mname, group, view)
    for (interp, sub), (ec, et), (bc, bt) in zip(METHODS, errs, BOUNDS[(vol, group)]):
        assert ec <= bc, f"{interp} subgrid={sub}: C rel RMSE {ec:.3g} > {bc}"
        assert et <= bt, f"{interp} subgrid={sub}: t max error {et:.3g} > {bt}"
    # the more expensive the method, the closer: sub-grid + cubic is the closest of all
    ec = [e[0] for e in errs]
    assert ec[3] <= min(ec) + 1e-7


@pytest.mark.parametrize("vol", list(VOLUMES))
@pytest.mark.parametrize("view", [("eye", (-20.0, -17.0, -25.0)), ("eye", (-9.0, -7.0, 9.4)),
                                  ("eye", (40.0, -15.0, 35.0)), ("direction", (-0.4, 1, 0.7))])
def test_subgrid_cures_light_diffusion_on_oblique_views(vol, view):
    """The paper's claim: the 3x sub-grid brings oblique views at least 3x closer to the truth."""
    ext, emi = VOLUMES[vol]
    ce, _ = rc.build_exact(ext, emi, **{view[0]: view[1]})
    err = {}
    for interp, sub in METHODS:
        c, _ = rc.build(ext, emi, interpolation=interp, subgrid=sub, **{view[0]: view[1]})
        err[(interp, sub)] = rel_rmse(c, ce)
    assert err[("linear", 3)] * 3 <= err[("linear", 1)], err
    assert err[("cubic", 3)] * 3 <= err[("linear", 1)], err
    assert err[("cubic", 3)] == min(err.values()), err


def test_clip_start_and_end_match_the_reference():
    ext, emi = VOLUMES["smooth"]
    eye = (10.3, 11.6, 9.2)
    ce, te = rc.build_exact(ext, emi, eye=eye, clip_start=3.0, clip_end=9.0)
    c0, _ = rc.build_exact(ext, emi, eye=eye)
    assert rel_rmse(ce, c0) > 0.1      # the clip range really changes the result
    for interp, sub in METHODS:
        c, t = rc.build(ext, emi, eye=eye, clip_start=3.0, clip_end=9.0, interpolation=interp, subgrid=sub)
        assert rel_rmse(c, ce) < 0.03
        assert np.abs(t - te).max() < 0.12
    idx = np.indices(ext.shape).transpose(1, 2, 3, 0)
    near = np.linalg.norm(idx - np.array(eye), axis=-1) <= 3.0
    assert np.all(te[near] == 1.0) and np.all(ce[near] == 0.0)


@pytest.mark.parametrize("interp, sub", METHODS)
def test_no_seams_along_the_planes_through_the_eye(interp, sub):
    """Octant edges (the planes x, y or z = eye) are where the wavefront's triangles meet: the
    error there must stay of the size it has elsewhere at the same distances.  (The octahedron
    folds there, so sub-grid + cubic drops to about sub-grid + linear's accuracy on those planes:
    measured 1.7x its error elsewhere, still 5x below plain linear.)"""
    ext, emi = VOLUMES["smooth"]
    eye = (10.3, 11.6, 9.2)
    ce, te = rc.build_exact(ext, emi, eye=eye)
    c, t = rc.build(ext, emi, eye=eye, interpolation=interp, subgrid=sub)
    err = np.abs(c - ce).sum(-1) + np.abs(t - te)
    idx = np.indices(ext.shape).transpose(1, 2, 3, 0)
    e0 = np.round(eye)
    on_plane = (np.abs(idx - e0) < 0.5).any(-1)
    r = np.linalg.norm(idx - np.asarray(eye), axis=-1)
    ring = (r > 4) & (r < 9)
    assert err[on_plane & ring].mean() <= 2.0 * err[~on_plane & ring].mean()
    assert err[on_plane & ring].max() <= 2.0 * err[~on_plane & ring].max()


@pytest.mark.parametrize("matrix", ["identity", "rotated"])
def test_orthographic_camera_plane_clips_like_the_reference(matrix):
    """An orthographic camera inside the volume (issue 18): rays start on its plane moved by
    clip_start and end at clip_end; the medium behind the plane adds nothing."""
    ext, emi = VOLUMES["smooth"]
    m = MATRICES[matrix]
    d = (0.2, -0.1, 1.0)
    origin = (11.0, 10.0, 6.3)          # the camera, inside the grid
    kw = dict(direction=d, index_to_world=m, origin=origin, clip_start=1.5, clip_end=11.0)
    ce, te = rc.build_exact(ext, emi, **kw)
    c0, t0 = rc.build_exact(ext, emi, direction=d, index_to_world=m)
    assert rel_rmse(ce, c0) > 0.1      # the plane really changes the result
    mm = np.eye(3) if m is None else np.asarray(m)
    f = mm @ np.asarray(d, float)
    f /= np.linalg.norm(f)
    idx = np.indices(ext.shape).transpose(1, 2, 3, 0).astype(float)
    depth = (idx - np.asarray(origin)) @ mm.T @ f
    behind = depth <= 1.5
    assert behind.any() and np.all(te[behind] == 1.0) and np.all(ce[behind] == 0.0)
    for interp, sub in METHODS:
        c, t = rc.build(ext, emi, interpolation=interp, subgrid=sub, **kw)
        assert np.all(t[behind] == 1.0) and np.all(c[behind] == 0.0), (interp, sub)
        assert rel_rmse(c, ce) < 0.05, (interp, sub, rel_rmse(c, ce))
        assert np.abs(t - te).max() < 0.12, (interp, sub)
    # A camera plane far behind the grid and no clip_end: the same as no plane at all.
    far = tuple(np.asarray(origin) - 1e4 * np.asarray(d))
    c1, t1 = rc.build(ext, emi, direction=d, index_to_world=m, origin=far)
    c2, t2 = rc.build(ext, emi, direction=d, index_to_world=m)
    assert np.array_equal(c1, c2) and np.array_equal(t1, t2)


@pytest.mark.parametrize("direction", [(0, 1, 0), (-1, 0, 0), (0, 0, -1)])
@pytest.mark.parametrize("clipped", [False, True])
def test_orthographic_along_a_grid_axis_every_method_is_exact(direction, clipped):
    """Along an index axis every lattice ray meets only lattice points, so no method interpolates
    between rays: all four give bitwise the same results (their one error is the step along the
    ray), and Quality = Auto takes linear there (addon/logic/quality.py)."""
    ext, emi = VOLUMES["sharp"]
    rgb = np.stack([ext, 0.5 * ext, 2.0 * ext], axis=-1)
    m = np.diag([0.5, 1.0, 2.0])
    kw = dict(direction=direction, index_to_world=m)
    if clipped:
        kw.update(origin=(11.0, 10.0, 9.5), clip_start=0.7, clip_end=9.0)
    for medium in (ext, rgb):
        c0, t0 = rc.build(medium, emi, **kw)
        for interp, sub in METHODS[1:]:
            c, t = rc.build(medium, emi, interpolation=interp, subgrid=sub, **kw)
            assert np.array_equal(c, c0) and np.array_equal(t, t0), (interp, sub)
    # Off the axis by 1% the methods differ (the premise of the rule is the alignment).
    tilted = tuple(np.asarray(direction, float) + 0.01 * np.asarray((1.0, 1.0, 1.0)))
    c1, _ = rc.build(ext, emi, direction=tilted, index_to_world=m)
    c3, _ = rc.build(ext, emi, direction=tilted, index_to_world=m, interpolation="cubic", subgrid=3)
    assert not np.array_equal(c1, c3)


def test_orthographic_origin_is_refused_for_perspective():
    ext, emi = VOLUMES["smooth"]
    with pytest.raises(ValueError, match="origin"):
        rc.build(ext, emi, eye=(1.0, 2.0, 3.0), origin=(0.0, 0.0, 0.0))
