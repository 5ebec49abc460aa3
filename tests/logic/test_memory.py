"""The memory budget's arithmetic (addon/logic/memory.py), on plain CPython."""
import pytest

from addon.logic import memory


def test_automatic_budget_is_a_fraction_of_physical_memory():
    assert memory.budget_bytes(0, physical=16 << 30) == 4 << 30
    assert memory.budget_bytes(512) == 512 << 20
    phys = memory.physical_memory()
    assert phys > 64 << 20
    assert memory.budget_bytes(0) == int(memory.DEFAULT_FRACTION * phys)
    with pytest.raises(ValueError, match="setting_mib"):
        memory.budget_bytes(-1)


def test_two_voxels_far_apart_are_refused_at_read():
    # The active box of two voxels 2000 apart, one voxel of background around it.
    why = memory.check_read((2003, 2003, 2003), 1, memory.budget_bytes(0, physical=64 << 30))
    assert why and "2003x2003x2003" in why and "GiB" in why and "Resolution Scale" in why
    assert memory.check_read((64, 64, 64), 1, 256 << 20) is None


def test_build_check_suggests_a_scale_that_fits():
    shape, budget = (1000, 60, 60), 256 << 20
    atlas = 1000 * 60 * 60          # an atlas about one pixel per voxel
    why = memory.check_build(shape, atlas, budget)
    assert why and "Resolution Scale" in why and "1000x60x60" in why
    s = memory.suggested_scale(shape, atlas, budget)
    assert 0.1 <= s < 1.0
    scaled = tuple(max(2, round(n * s)) for n in shape)
    assert memory.build_bytes(scaled, memory.voxels(scaled), False) <= budget
    # a finer one by 0.05 would not (the suggestion is the largest multiple of 0.05 that fits)
    finer = tuple(max(2, round(n * (s + 0.1))) for n in shape)
    assert memory.build_bytes(finer, memory.voxels(finer), False) > budget
    assert memory.check_build((32, 32, 32), 32 ** 3, budget) is None
    assert memory.suggested_scale((32, 32, 32), 32 ** 3, budget) == 1.0


def test_rgb_costs_more():
    assert memory.build_bytes((10, 10, 10), 1000, rgb=True) > memory.build_bytes((10, 10, 10), 1000)
    assert memory.read_bytes((10, 10, 10), 1, rgb=True) > memory.read_bytes((10, 10, 10), 1)
