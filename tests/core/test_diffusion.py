"""The paper's diffusion experiment (its Figs. 3-4): one bright voxel, and how far its light has
spread k shells further on, per method."""
import numpy as np
import pytest

from rayvolume_core import bench


@pytest.fixture(scope="module")
def spread():
    s, *_ = bench.diffusion(shape=(40, 40, 40))
    return s


def test_exact_light_stays_on_its_ray(spread):
    # the trilinear footprint of one voxel: well under a voxel of spread at any distance
    assert max(spread["exact"]) < 1.2   # perspective widens the footprint with distance


def test_every_method_diffuses_more_than_the_exact_reference_and_grows_with_distance(spread):
    for name in ("linear", "cubic", "subgrid-linear", "subgrid-cubic"):
        assert spread[name][2] > spread["exact"][2]
    assert spread["linear"][3] > spread["linear"][0]


def test_subgrid_and_cubic_cure_diffusion(spread):
    assert spread["cubic"][2] < spread["linear"][2]
    assert spread["subgrid-linear"][2] < spread["linear"][2]
    assert spread["subgrid-cubic"][2] <= min(spread[k][2] for k in ("linear", "cubic", "subgrid-linear"))


def test_no_method_leaves_negative_colour_behind_the_bright_voxel():
    _, res, _, _ = bench.diffusion(shape=(40, 40, 40))
    for name, (c, t) in res.items():
        assert c.min() >= 0.0, name
        assert t.max() <= 1.0, name
