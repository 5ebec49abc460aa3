"""Quality = Auto's rule (addon/logic/quality.py) on plain CPython: the choice for media and views
whose needs are known, and its inputs' validation."""
import math

import numpy as np
import pytest

from addon.logic import quality

N = 32


def _ball(soft, depth=1.0, n=N):
    idx = np.indices((n, n, n)).transpose(1, 2, 3, 0).astype(np.float32)
    r = np.linalg.norm((idx - (n - 1) / 2) / (n / 2), axis=-1)
    return (np.clip((0.8 - r) / soft, 0, 1) * depth).astype(np.float32)


def test_a_thin_dense_layer_gets_the_sub_grid():
    ext = np.zeros((N, N, N), np.float32)
    ext[:, :, N // 2 - 1:N // 2 + 1] = 3.0          # two voxels, optical depth 3 each
    for inside in (False, True):
        ch = quality.choose(quality.medium_stats(ext, 1.0), ppv=2.0, eye_inside=inside)
        assert ch.subgrid == 3 and ch.interpolation == "cubic"
        assert "sub-grid 3" in ch.reason


def test_a_smooth_thin_fog_gets_the_cheap_method():
    ext = _ball(soft=0.8, depth=0.01, n=256)          # resolved by the grid: tiny jumps
    med = quality.medium_stats(ext, 1.0)
    assert med.jump < 0.02 and med.voxel_depth < 0.05
    ch = quality.choose(med, ppv=2.0, eye_inside=True)
    assert (ch.interpolation, ch.subgrid, ch.resolution_scale) == ("linear", 1, 1.0)
    # Seen from outside, linear's diffusion shows: cubic.
    assert quality.choose(med, ppv=2.0, eye_inside=False).interpolation == "cubic"


def test_a_moderately_smooth_cloud_gets_cubic_without_the_sub_grid_from_inside():
    med = quality.medium_stats(_ball(soft=0.8, depth=0.01, n=48), 1.0)
    ch = quality.choose(med, ppv=2.0, eye_inside=True)
    assert (ch.interpolation, ch.subgrid) == ("cubic", 1)
    assert quality.choose(med, ppv=2.0, eye_inside=False).subgrid == 3


def test_a_distant_small_volume_is_built_coarser_but_never_coarser_than_its_pixels():
    med = quality.medium_stats(_ball(soft=0.5, depth=0.01), 1.0)
    far = quality.choose(med, ppv=0.1, eye_inside=False)      # ten voxels per pixel
    assert far.resolution_scale < 1.0
    assert 0.1 / far.resolution_scale <= 0.5                    # a voxel still covers <= half a pixel
    near = quality.choose(med, ppv=1.0, eye_inside=False)
    assert near.resolution_scale == 1.0
    for ppv in np.geomspace(0.01, 0.5, 17):
        s = quality.choose(med, ppv=float(ppv), eye_inside=False).resolution_scale
        assert s in quality.SCALE_STEPS and ppv / s <= 0.5 + 1e-9


def test_a_sharp_medium_out_of_every_method_s_reach_is_built_finer():
    box = np.zeros((N, N, N), np.float32)
    box[8:24, 8:24, 8:24] = 0.1
    med = quality.medium_stats(box, 1.0)
    assert med.jump > 0.5
    fine = quality.choose(med, ppv=1.0, eye_inside=False, voxels=box.size)
    assert (fine.subgrid, fine.resolution_scale) == (3, 2.0), fine.reason
    # Not for a grid that would grow past the cap, nor when the voxel count is not known.
    assert quality.choose(med, 1.0, False, voxels=quality.MAX_FINE_VOXELS).resolution_scale == 1.0
    assert quality.choose(med, 1.0, False).resolution_scale == 1.0
    # A smooth medium does not need it.
    smooth = quality.medium_stats(_ball(soft=0.8, depth=0.01, n=256), 1.0)
    assert quality.choose(smooth, 1.0, True, voxels=1000).resolution_scale == 1.0


def test_an_orthographic_view_along_a_grid_axis_gets_linear():
    ext = np.zeros((N, N, N), np.float32)
    ext[:, :, N // 2 - 1:N // 2 + 1] = 3.0          # a thin dense layer: the sub-grid otherwise
    med = quality.medium_stats(ext, 1.0)
    ch = quality.choose(med, ppv=2.0, eye_inside=False, along_axis=True)
    assert (ch.interpolation, ch.subgrid, ch.resolution_scale) == ("linear", 1, 1.0)
    assert "grid axis" in ch.reason
    assert quality.choose(med, ppv=0.1, eye_inside=False, along_axis=True).resolution_scale < 1.0
    assert quality.choose(med, ppv=2.0, eye_inside=False).subgrid == 3


def test_along_a_grid_axis_in_index_space():
    a2w = np.diag([0.5, 1.0, 2.0, 1.0])
    shape = (40, 30, 20)
    for d in ((0, 1, 0), (0, -3, 0), (1, 0, 0), (0, 0, -1)):
        assert quality.along_a_grid_axis(a2w, shape, d)
    assert not quality.along_a_grid_axis(a2w, shape, (0.01, 1, 0))
    # A drift of 1e-5 per step over 39 steps is 4e-4 voxels: aligned; 1e-4 per step is not.
    assert quality.along_a_grid_axis(a2w, shape, (1, 1e-5, 0))
    assert not quality.along_a_grid_axis(a2w, shape, (1, 1e-4, 0))
    # A grid rotated 90 degrees about Z: world X runs along its index Y.
    rot = np.array([[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], float)
    assert quality.along_a_grid_axis(rot, shape, (1, 0, 0))
    assert not quality.along_a_grid_axis(rot @ np.diag([1, 1, 1, 1.0]), shape, (1, 1, 0))
    # Sheared grid: a world axis is no index axis.
    shear = np.eye(4)
    shear[0, 1] = 0.3
    assert not quality.along_a_grid_axis(shear, shape, (0, 1, 0))
    assert quality.along_a_grid_axis(shear, shape, (0.3, 1, 0))


def test_target_error_moves_the_trade():
    med = quality.medium_stats(_ball(soft=0.2, depth=0.05), 1.0)
    strict = quality.choose(med, 2.0, False, target_error=0.001)
    loose = quality.choose(med, 2.0, False, target_error=0.5)
    assert strict.subgrid == 3
    assert loose.subgrid == 1 and loose.interpolation == "linear"
    costs = [quality.ERROR_MODEL[(c.interpolation, c.subgrid)][0]
             for c in (quality.choose(med, 2.0, False, target_error=te) for te in np.geomspace(1e-4, 1.0, 12))]
    assert costs == sorted(costs, reverse=True)     # a looser target never costs more


def test_predicted_errors_order_the_methods():
    for inside in (False, True):
        for jump in (0.02, 0.1, 0.5, 1.0):
            e = [quality.predicted_error(m, jump, inside) for m in (("linear", 1), ("cubic", 1), ("cubic", 3))]
            assert e[0] > e[1] > e[2]


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "1", None])
def test_bad_target_error_is_a_value_error_naming_it(bad):
    med = quality.medium_stats(_ball(0.5), 1.0)
    with pytest.raises(ValueError, match="target_error"):
        quality.choose(med, 1.0, False, target_error=bad)


def test_medium_stats_inputs():
    with pytest.raises(ValueError, match="extinction"):
        quality.medium_stats(np.zeros((4, 4), np.float32), 1.0)
    with pytest.raises(ValueError, match="voxel_length"):
        quality.medium_stats(np.zeros((4, 4, 4), np.float32), 0.0)
    empty = quality.medium_stats(np.zeros((4, 4, 4), np.float32), 1.0)
    assert empty.empty and quality.choose(empty, 1.0, False).subgrid == 1
    with pytest.raises(ValueError, match="target_error"):
        quality.choose(empty, 1.0, False, target_error=True)
    rgb = np.stack([_ball(0.5), _ball(0.5) * 2, _ball(0.5)], axis=-1)
    assert quality.medium_stats(rgb, 1.0).voxel_depth == pytest.approx(2.0)
    one = quality.medium_stats(np.ones((1, 1, 1), np.float32), 0.5)
    assert one.jump == 0.0 and one.voxel_depth == 0.5


def test_statistics_of_a_big_grid_read_a_strided_part():
    big = np.zeros((200, 200, 200), np.float32)
    big[50:150, 50:150, 50:150] = 1.0
    med = quality.medium_stats(big, 1.0)
    assert med.voxel_depth == 1.0 and med.jump == 0.0   # 99% of neighbour pairs do not jump
    noisy = np.random.default_rng(0).random((200, 200, 200), dtype=np.float32)
    assert quality.medium_stats(noisy, 1.0).jump > 0.5


def test_modes_and_fixed_choices():
    assert quality.MODES[0] == "AUTO"
    assert (quality.DRAFT.interpolation, quality.DRAFT.subgrid) == ("linear", 1)
    assert (quality.FINAL.interpolation, quality.FINAL.subgrid) == ("cubic", 3)


def _cam(position):
    m = np.eye(4)
    m[:3, 3] = position
    return m


def test_view_footprint_perspective_and_orthographic():
    a2w = np.diag([0.1, 0.1, 0.1, 1.0])          # 10 cm voxels, box 0..3.1 m
    a2w[:3, 3] = (0.0, 0.0, 0.0)
    shape = (32, 32, 32)
    ppv, inside = quality.view_footprint(a2w, shape, _cam((1.5, 1.5, 1.5)), False, focal_pixels=1000.0)
    assert inside and ppv == pytest.approx(1000.0)      # capped at one voxel away
    ppv, inside = quality.view_footprint(a2w, shape, _cam((1.5, 1.5, 103.15)), False, focal_pixels=1000.0)
    assert not inside and ppv == pytest.approx(0.1 * 1000.0 / 100.0, rel=1e-6)
    ppv, inside = quality.view_footprint(a2w, shape, _cam((1.5, 1.5, 50.0)), True, ortho_scale=8.0,
                                         width_pixels=160)
    assert not inside and ppv == pytest.approx(0.1 * 160 / 8.0)
    # Anisotropic voxels: the largest length counts.
    a2w[2, 2] = 0.5
    ppv, _ = quality.view_footprint(a2w, shape, _cam((1.5, 1.5, 1000.0)), True, ortho_scale=10.0, width_pixels=100)
    assert ppv == pytest.approx(0.5 * 100 / 10.0)
