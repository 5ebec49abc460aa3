"""The object transform's effect on the medium (docs/method.md, "Object transforms") and the
resolution scale's refinement, on plain CPython."""
import numpy as np
import pytest

from addon.logic import camera_math, material_eval, resample
from test_logic import link, node, val


def _affine(linear):
    m = np.eye(4)
    m[:3, :3] = linear
    m[:3, 3] = (4.0, -2.0, 7.0)       # translation plays no part
    return m


@pytest.mark.parametrize("linear, expected", [
    (np.eye(3), 1.0),
    (np.diag([0.6, 0.6, 0.6]), 1 / 0.6),
    (np.diag([-1.0, 1.0, 1.0]), 1.0),                                  # mirrored: no change
    (np.diag([1.0, 1.0, 0.6]), 1 / np.sqrt((1 + 1 + 0.36) / 3)),
    (np.diag([2.0, 2.0, 0.5]), 1 / np.sqrt((4 + 4 + 0.25) / 3)),
])
def test_density_scale_is_blenders_for_scale_and_mirroring(linear, expected):
    assert camera_math.density_scale(_affine(linear)) == pytest.approx(expected, rel=1e-12)


def test_density_scale_of_rotation_and_shear_uses_the_diagonal_direction():
    c, s = np.cos(0.7), np.sin(0.7)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    assert camera_math.density_scale(_affine(rz)) == pytest.approx(1.0, rel=1e-12)
    shear = np.diag([2.0, 1.0, 0.5]) @ rz @ np.diag([1.0, 0.7, 1.3])   # scaled parent of a rotated child
    d = np.full(3, 1 / np.sqrt(3))
    assert camera_math.density_scale(_affine(shear)) == pytest.approx(1 / np.linalg.norm(shear @ d), rel=1e-12)


def test_density_scale_is_one_in_world_space():
    assert camera_math.density_scale(_affine(np.diag([0.2, 3.0, 1.0])), object_space=False) == 1.0


def test_media_scale_every_coefficient():
    nodes = {"Shader": node("ShaderNodeVolumePrincipled", {
        "Color": val([0.6, 0.6, 0.6, 1]), "Density": val(2.0), "Density Attribute": val("density"),
        "Anisotropy": val(0.0), "Absorption Color": val([0, 0, 0, 1]), "Emission Strength": val(1.5),
        "Emission Color": val([1, 0.5, 0.25, 1]), "Blackbody Intensity": val(0.0)}),
        "Out": node("ShaderNodeOutputMaterial", {"Volume": link("Shader", "Volume")})}
    desc = {"output": "Out", "nodes": nodes}
    d = np.linspace(0, 2, 24).reshape((2, 3, 4)).astype(np.float32)
    one = material_eval.evaluate_media(desc, {"density": d}, d.shape)
    two = material_eval.evaluate_media(desc, {"density": d}, d.shape, density_scale=2.5)
    for k in ("extinction", "emission", "scattering"):
        assert np.asarray(one[k]).max() > 0, k
        assert np.allclose(two[k], 2.5 * np.asarray(one[k]), rtol=1e-6), k


def test_refined_grid_is_the_same_trilinear_medium():
    rng = np.random.default_rng(3)
    grid = rng.random((5, 4, 6)).astype(np.float32)
    for k in (2, 3):
        shape = resample.new_shape(grid.shape, float(k))
        assert shape == tuple(k * (n - 1) + 1 for n in grid.shape)
        fine = resample.resample(grid, shape)
        old = resample.index_map(grid.shape, shape)
        assert np.allclose(np.diag(old)[:3], 1.0 / k)
        # old voxel centres are nodes of the new lattice and keep their values
        assert np.allclose(fine[::k, ::k, ::k], grid, atol=1e-6)
        # and the trilinear medium between them is the same function
        pts = rng.random((200, 3)) * (np.array(grid.shape) - 1)
        assert np.allclose(_trilinear(fine, pts * k), _trilinear(grid, pts), atol=1e-5)


def test_scale_between_one_and_the_next_whole_factor_rounds():
    assert resample.new_shape((10, 10, 1), 1.4) == (10, 10, 1)
    assert resample.new_shape((10, 10, 1), 1.5) == (19, 19, 1)
    with pytest.raises(ValueError, match="scale"):
        resample.new_shape((4, 4, 4), 4.5)


def _trilinear(g, p):
    lo = np.minimum(np.floor(p).astype(int), np.array(g.shape) - 2)
    f = p - lo
    out = np.zeros(len(p))
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                w = (f[:, 0] if dx else 1 - f[:, 0]) * (f[:, 1] if dy else 1 - f[:, 1]) * (f[:, 2] if dz else 1 - f[:, 2])
                out += w * g[lo[:, 0] + dx, lo[:, 1] + dy, lo[:, 2] + dz]
    return out
