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
