"""Pure logic of issue 6: which boxes overlap, the joint grid's frame, trilinear resampling."""
import numpy as np
import pytest

from addon.logic import joint_grid, overlap


def grid(origin, voxel, angles=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0)):
    ax, ay, az = angles
    rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = rz @ ry @ rx @ np.diag(scale) * voxel
    m[:3, 3] = origin
    return m


def test_groups_join_only_real_overlaps():
    a = ((10, 10, 10), grid((0, 0, 0), 0.1))
    b = ((10, 10, 10), grid((0.5, 0.5, 0.5), 0.2))          # overlaps a
    c = ((10, 10, 10), grid((5, 0, 0), 0.1))                # far away
    d = ((10, 10, 10), grid((-1.0, 0, 0), 0.1))             # touches a's cell box face only
    assert overlap.groups([a, b, c, d]) == [[0, 1], [2], [3]]
    # chains: a-b and b-e overlap, so a, b, e form one group although a and e do not touch
    e = ((10, 10, 10), grid((2.3, 2.3, 2.3), 0.1))
    assert overlap.penetration(overlap.box(*a), overlap.box(*e)) < 0
    assert overlap.groups([a, b, e]) == [[0, 1, 2]]


def test_oriented_boxes_not_just_their_bounding_boxes():
    a = ((10, 10, 10), grid((0, 0, 0), 0.1))
    # A long thin box rotated -45 degrees about z, lying diagonally past a's corner (0.95, 0.95):
    # the axis-aligned bounding boxes overlap, the oriented boxes do not (the corner is 0.21 from
    # the box's mid-line, its half width is 0.1).
    m = grid((0, 0, 0), 0.1, angles=(0, 0, -np.pi / 4))
    m[:3, 3] = np.array([1.1, 1.1, 0.45]) - m[:3, :3] @ np.array([19.5, 0.5, 0.5])
    b = ((40, 2, 2), m)
    cb, hb = overlap.box(*b)
    corners = cb + np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) @ hb
    assert np.all(corners.min(axis=0) < 0.95) and np.all(corners.max(axis=0) > -0.05)   # AABBs overlap
    assert overlap.penetration(overlap.box(*a), overlap.box(*b)) < 0
    assert overlap.groups([a, b]) == [[0], [1]]


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="shape"):
        overlap.box((0, 4, 4), np.eye(4))
    with pytest.raises(ValueError, match="array_to_world"):
        overlap.box((4, 4, 4), np.eye(3))
    with pytest.raises(ValueError, match="members"):
        joint_grid.frame([])


def test_frame_is_the_finest_lattice_covering_all():
    fine = ((20, 20, 20), grid((0.3, 0.2, 0.1), 0.05))
    coarse = ((10, 10, 10), grid((0, 0, 0), 0.2, angles=(0.3, 0.2, 0.5)))
    jf = joint_grid.frame([coarse, fine])
    assert jf.finest == 1 and jf.coarsened == 1.0
    # The fine grid's voxels are joint voxels (integer offset, same axes)
    off = np.linalg.inv(jf.array_to_world) @ fine[1]
    np.testing.assert_allclose(off[:3, :3], np.eye(3), atol=1e-9)
    np.testing.assert_allclose(off[:3, 3], np.rint(off[:3, 3]), atol=1e-9)
    # Every corner of both boxes lies inside the joint box
    inv = np.linalg.inv(jf.array_to_world)
    for s, m in (fine, coarse):
        c = np.array([[x, y, z, 1] for x in (0, s[0] - 1) for y in (0, s[1] - 1) for z in (0, s[2] - 1)])
        q = (inv @ m @ c.T).T[:, :3]
        assert np.all(q >= -1e-6) and np.all(q <= np.array(jf.shape) - 1 + 1e-6)
    # Bounded resolution: coarsened by one factor
    small = joint_grid.frame([coarse, fine], max_voxels=5000)
    assert np.prod(small.shape) <= 5000 and small.coarsened > 1.0


def test_resampling_is_trilinear_and_sums():
    src_m = grid((0.31, 0.22, 0.13), 0.13, angles=(0.2, 0.5, 0.7), scale=(1.0, 1.4, 0.8))
    fine_m = grid((0, 0, 0), 0.05)
    lin = np.fromfunction(lambda i, j, k: 1 + i + 2 * j + 3 * k, (8, 8, 8)).astype(np.float32)
    const = np.full((30, 30, 30), 0.5, dtype=np.float32)
    jf = joint_grid.frame([((8, 8, 8), src_m), ((30, 30, 30), fine_m)])
    emi = np.zeros((8, 8, 8, 3), np.float32)
    emi[..., 1] = lin
    ext, emi_j = joint_grid.combine(jf, [(lin, emi, src_m), (const, np.zeros((30, 30, 30, 3), np.float32), fine_m)])
    j2s = np.linalg.inv(src_m) @ jf.array_to_world
    j2f = np.linalg.inv(fine_m) @ jf.array_to_world
    idx = np.argwhere(np.ones(jf.shape, bool))
    h = np.c_[idx, np.ones(len(idx))]
    q = (h @ j2s.T)[:, :3]
    r = (h @ j2f.T)[:, :3]
    in_s = np.all((q >= 0) & (q <= 7), axis=1)
    in_f = np.all((r >= 0) & (r <= 29), axis=1)
    expect = np.where(in_s, 1 + q[:, 0] + 2 * q[:, 1] + 3 * q[:, 2], 0) + np.where(in_f, 0.5, 0)
    both = in_s & in_f
    assert both.sum() > 100 and (in_s & ~in_f).sum() > 100
    # (leave out the one-voxel band where the fine grid fades to zero beyond its outer centres)
    clear = in_s & (in_f | ~np.all((r > -1) & (r < 30), axis=1))
    sel = tuple(idx[clear].T)
    np.testing.assert_allclose(ext[sel], expect[clear], atol=1e-4)
    np.testing.assert_allclose(emi_j[sel][:, 1], (expect - np.where(in_f, 0.5, 0))[clear], atol=1e-4)
    assert np.all(emi_j[..., 0] == 0)
    # Far outside both grids (beyond the one-voxel fade): nothing
    far = ~np.all((q >= -1) & (q <= 8), axis=1) & ~np.all((r >= -1) & (r <= 30), axis=1)
    assert far.sum() > 0 and np.all(ext[tuple(idx[far].T)] == 0)


def test_rgb_extinction_broadcasts():
    m = grid((0, 0, 0), 0.1)
    grey = np.ones((4, 4, 4), np.float32)
    rgb = np.ones((4, 4, 4, 3), np.float32) * np.array([1, 2, 3], np.float32)
    jf = joint_grid.frame([((4, 4, 4), m), ((4, 4, 4), m)])
    z = np.zeros((4, 4, 4, 3), np.float32)
    ext, _ = joint_grid.combine(jf, [(grey, z, m), (rgb, z, m)])
    assert ext.shape == (4, 4, 4, 3)
    np.testing.assert_allclose(ext[1, 1, 1], [2, 3, 4])


# -- the paper's translucent slices (logic/slices.py) --------------------------------------------
from addon.logic import slices  # noqa: E402


def test_the_host_is_the_largest_box_ties_to_the_first():
    assert slices.choose_host(["a", "b", "c"], [2.0, 5.0, 1.0]) == ["b", "a", "c"]
    assert slices.choose_host(["a", "b", "c"], [3.0, 1.0, 3.0]) == ["a", "b", "c"]
    assert slices.choose_host(["a", "b"], [1.0, 1.0 + 1e-9]) == ["b", "a"]


def _camera(eye, target):
    f = np.asarray(target, float) - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, (0, 0, 1.0))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = r, u, -f, eye
    return m


def test_slices_are_the_box_sections_far_first():
    a2w = grid((0.3, -0.2, 0.1), 0.1, angles=(0.4, 0.6, 0.9), scale=(1.3, 0.8, 1.0))
    shape = (20, 14, 9)
    eye = np.array([4.0, -3.0, 2.5])
    cam = _camera(eye, (1.0, 0.5, 0.5))
    r, u, f = cam[:3, 0], cam[:3, 1], -cam[:3, 2]
    corners = slices.box_corners(shape, a2w)
    z, spacing = slices.depths(corners, eye, f, 0.05)
    assert spacing == 0.05 and np.all(np.diff(z) < 0)               # far first, evenly spaced
    assert np.allclose(np.diff(z), -0.05)
    cz = (corners - eye) @ f
    assert z.min() >= cz.min() and z.max() <= cz.max() and z.max() > cz.max() - 0.05
    poly, n = slices.polygons(corners, eye, f, r, u, z)
    assert np.all((n >= 3) & (n <= 6))
    assert np.allclose((poly - eye) @ f, z[:, None])                   # each on its plane
    idx = (poly - a2w[:3, 3]) @ np.linalg.inv(a2w[:3, :3]).T           # inside the box
    assert np.all(idx > -1e-9) and np.all(idx < np.array(shape) - 1 + 1e-9)
    # The fan covers the section: its area equals the box volume's slice area, integrated over z
    # (sum of areas x spacing ~ volume of the box through the outer voxel centres).
    tris = slices.fan_faces(len(z)).reshape(len(z), -1, 3) - (np.arange(len(z)) * slices.VERTS_PER_SLICE)[:, None, None]
    flat = poly
    area = np.zeros(len(z))
    for k in range(len(z)):
        p = flat[k][tris[k]]
        area[k] = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    vol = abs(np.linalg.det(a2w[:3, :3])) * np.prod(np.array(shape) - 1)
    assert abs(area.sum() * spacing - vol) < 0.02 * vol
    # Too many planes for MAX_SLICES: the spacing grows instead.
    z2, s2 = slices.depths(corners, eye, f, 1e-4)
    assert len(z2) <= slices.MAX_SLICES and s2 > 1e-4


def test_slices_composite_converges_to_the_summed_media():
    """Formula (3) over n slabs of a homogeneous guest inside an emitting host (host's exact
    ray-volume at each slice): converges to the exact integral of the summed media as the spacing
    shrinks (first order: the slab terms are exact, the host is taken at the slab's front)."""
    phi_a, psi_a, phi_b, psi_b = 0.7, np.array([0.3, 0.2, 0.1]), 1.9, np.array([0.1, 0.5, 0.9])
    length = 2.0
    exact = (psi_a + psi_b) / (phi_a + phi_b) * (1 - np.exp(-(phi_a + phi_b) * length))

    def composite(n):
        d = length / n
        pix, tacc = np.zeros(3), 1.0
        for k in range(n):
            ta = np.exp(-phi_a * (k + 0.5) * d)          # the slice in the slab's middle
            tp, cp = slices.slab(phi_b, psi_b, d)
            em, _ = slices.fragment(psi_a / phi_a * (1 - ta), ta, tp, cp)
            pix, tacc = pix + tacc * em, tacc * tp
        # the host's far end, behind the last slice: C(z_e) on the hull's back face
        return pix + tacc * psi_a / phi_a * (1 - np.exp(-phi_a * length))

    errs = [np.abs(composite(n) - exact).max() for n in (10, 40, 160)]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 2e-3
    tp0, cp0 = slices.slab(0.0, psi_b, 0.1)                   # phi -> 0: psi d, transparent
    assert tp0 == 1.0 and np.allclose(cp0, psi_b * 0.1)
    tp1, cp1 = slices.slab(1e-5, psi_b, 0.1)
    assert np.allclose(cp1, psi_b * 0.1, rtol=1e-5)


def test_host_is_sampled_at_the_ray_exit_behind_its_box():
    n1 = np.array([9.0, 9.0, 9.0])
    e = np.array([-5.0, 4.5, 4.5])
    inside = slices.host_point([3.0, 4.5, 4.5], e, n1)
    assert np.allclose(inside, [3.0, 4.5, 4.5])
    behind = slices.host_point([20.0, 4.5, 4.5], e, n1)
    assert np.allclose(behind, [9.0, 4.5, 4.5], atol=1e-5)
    before = slices.host_point([-1.0, 4.5, 4.5], e, n1)       # in front of the box: itself (outside)
    assert np.allclose(before, [-1.0, 4.5, 4.5])
    s, a = slices.medium_encoding(np.array([[[0.0, 2.0], [1.0, 4.0]]]))
    assert s == 4.0 and np.allclose(s * (1 - a), [[[0.0, 2.0], [1.0, 4.0]]])
