"""The lighting maths (logic/lighting.py), the scattering read from materials and numerical
stability, on plain CPython (the light builds' cache and skipping: tests/addon/test_lighting_setup.py)."""
import math

import numpy as np
import pytest

import rayvolume_core
from addon.logic import lighting, material_eval
from test_logic import link, node, val


def _sphere_grid(n=400):
    """Quadrature over the sphere in cos(theta) (the phase function depends on it only), nodes
    crowded at cos = +-1 (c = +-(1 - x^4)) where a strongly peaked lobe lives."""
    x = (np.arange(n) + 0.5) / n
    c = 1.0 - x ** 4
    w = 2.0 * math.pi * 4.0 * x ** 3 / n
    return np.concatenate([c, -c]), np.concatenate([w, w])


@pytest.mark.parametrize("g", [-0.9, -0.3, 0.0, 0.3, 0.8, 0.999])
def test_henyey_greenstein_is_normalised_with_mean_cosine_g(g):
    c, w = _sphere_grid(200000)
    p = lighting.hg_phase(c, g)
    assert np.sum(p * w) == pytest.approx(1.0, rel=2e-3)
    g_used = min(g, lighting.G_LIMIT)
    assert np.sum(c * p * w) == pytest.approx(g_used, abs=3e-3)
    if g > 0:   # forward: the peak is along the light's propagation (cos = 1)
        assert lighting.hg_phase(1.0, g) > lighting.hg_phase(-1.0, g)


def test_blender_light_units_follow_cycles():
    m = np.eye(4)
    m[:3, 3] = (1.0, 2.0, 3.0)
    sun = lighting.from_blender("S", "SUN", (1.0, 0.5, 0.25), 3.0, m, exposure=1.0)
    assert sun.power == pytest.approx((6.0, 3.0, 1.5))            # irradiance, W/m^2
    assert sun.direction == pytest.approx((0.0, 0.0, -1.0))       # lights shine along -Z
    pt = lighting.from_blender("P", "POINT", (1, 1, 1), 100.0, m)
    assert pt.power[0] == pytest.approx(100.0 / (4 * math.pi))     # intensity, W/sr
    assert pt.position == pytest.approx((1.0, 2.0, 3.0))
    e, prop = lighting.irradiance(pt, np.array([[1.0, 2.0, 13.0]]), h=0.01)
    assert e[0, 0] == pytest.approx(100.0 / (4 * math.pi) / 100.0, rel=1e-5)   # I / d^2
    assert prop[0] == pytest.approx((0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="kind"):
        lighting.from_blender("A", "AREA", (1, 1, 1), 1.0, m)


def test_spot_cone_and_blend():
    cos_half = math.cos(math.radians(30))
    assert lighting.spot_factor(math.cos(math.radians(31)), cos_half, 0.2) == 0.0
    assert lighting.spot_factor(1.0, cos_half, 0.2) == 1.0
    edge = cos_half + 0.5 * (1 - cos_half) * 0.2
    assert lighting.spot_factor(edge, cos_half, 0.2) == pytest.approx(0.5)
    assert lighting.spot_factor(cos_half + 1e-9, cos_half, 0.0) == 1.0


def test_point_light_falloff_near_and_far():
    h = 0.1
    # Soft falloff: a disc facing the point, I / (d^2 + R^2).
    assert lighting.falloff(0.09, 0.2, True, h) == pytest.approx(1.0 / (0.09 + 0.04))
    # Hard falloff: a sphere; 1 / d^2 far away, bounded near it.
    assert lighting.falloff(1e4, 0.2, False, h) == pytest.approx(1e-4, rel=1e-5)
    assert lighting.falloff(0.0, 0.2, False, h) == pytest.approx(2.0 / 0.04)
    # Radius 0 inside a voxel: the mean of 1/r^2 over a ball of the voxel's volume, 3 / R^2.
    r_eq = h * (3.0 / (4.0 * math.pi)) ** (1.0 / 3.0)
    assert lighting.falloff(0.0, 0.0, True, h) == pytest.approx(3.0 / r_eq ** 2)


def test_in_scattering_of_a_uniform_medium():
    """sigma_s E T p: isotropic, a sun, no shadow -> sigma_s E / (4 pi); forward scattering towards
    an eye that looks into the light."""
    sun = lighting.Light("S", "SUN", (2.0, 2.0, 2.0), direction=(1.0, 0.0, 0.0))
    pos = np.zeros((2, 2, 2, 3))
    add = lighting.in_scattered(np.full((2, 2, 2), 0.5), 0.0, [(sun, np.ones((2, 2, 2)))], pos, 0.1,
                                eye=(-5.0, 0.0, 0.0))
    assert np.allclose(add, 0.5 * 2.0 / (4 * math.pi))
    towards = lighting.in_scattered(np.ones(1), 0.6, [(sun, np.ones(1))], np.zeros((1, 3)), 0.1, eye=(9.0, 0, 0))
    away = lighting.in_scattered(np.ones(1), 0.6, [(sun, np.ones(1))], np.zeros((1, 3)), 0.1, eye=(-9.0, 0, 0))
    assert towards[0, 0] == pytest.approx(lighting.hg_phase(1.0, 0.6) * 2.0)
    assert towards[0, 0] > 10 * away[0, 0]
    world = lighting.world_light("W", (0.1, 0.2, 0.3))
    amb = lighting.in_scattered(np.ones(1), 0.9, [(world, np.ones(1))], np.zeros((1, 3)), 0.1, eye=(9.0, 0, 0))
    assert amb[0] == pytest.approx((0.1, 0.2, 0.3))      # sigma_s L_w, whatever g


def test_negligible_lights_are_skipped():
    lo, hi = np.zeros(3), np.ones(3)
    near = lighting.Light("P", "POINT", (1.0,) * 3, position=(0.5, 0.5, 2.0))
    assert lighting.influence_bound(near, lo, hi, 1.0, 0.0, 0.05) > lighting.NEGLIGIBLE
    far = lighting.Light("P", "POINT", (1.0,) * 3, position=(0.5, 0.5, 1e4))
    assert lighting.influence_bound(far, lo, hi, 1.0, 0.0, 0.05) < lighting.NEGLIGIBLE
    away = lighting.Light("S", "SPOT", (1e3,) * 3, position=(0.5, 0.5, 3.0), direction=(0.0, 0.0, 1.0),
                          cos_half=math.cos(math.radians(20)), blend=0.1)
    assert lighting.influence_bound(away, lo, hi, 1.0, 0.0, 0.05) == 0.0
    sun = lighting.Light("S", "SUN", (1.0,) * 3)
    assert lighting.influence_bound(sun, lo, hi, 0.0, 0.0, 0.05) == 0.0      # nothing scatters


def _media(nodes):
    desc = {"output": "Out", "nodes": dict(nodes, Out=node("ShaderNodeOutputMaterial", {"Volume": link("Shader", "Volume")}))}
    d = np.linspace(0, 2, 24).reshape((2, 3, 4)).astype(np.float32)
    return material_eval.evaluate_media(desc, {"density": d}, d.shape), d


def test_principled_volume_scattering_and_anisotropy():
    m, d = _media({"Shader": node("ShaderNodeVolumePrincipled", {
        "Color": val([0.6, 0.6, 0.6, 1]), "Density": val(2.0), "Density Attribute": val("density"),
        "Anisotropy": val(0.4), "Absorption Color": val([0, 0, 0, 1]), "Emission Strength": val(0.0),
        "Blackbody Intensity": val(0.0)})})
    assert np.allclose(m["scattering"], 0.6 * 2 * d, rtol=1e-6)
    assert np.allclose(m["extinction"], 2 * d, rtol=1e-6)            # sigma_a + sigma_s
    assert m["anisotropy"] == pytest.approx(0.4)
    assert not any("absorption (no" in w for w in m["warnings"])


def test_volume_scatter_plus_absorption():
    m, d = _media({
        "Sc": node("ShaderNodeVolumeScatter", {"Color": val([0.5, 0.5, 0.5, 1]), "Density": val(3.0),
                                               "Anisotropy": val(-0.2)}),
        "Ab": node("ShaderNodeVolumeAbsorption", {"Color": val([0, 0, 0, 1]), "Density": val(1.0)}),
        "Shader": node("ShaderNodeAddShader", {"Shader": link("Sc", "Volume"), "Shader_001": link("Ab", "Volume")}),
    })
    assert np.allclose(m["scattering"], 1.5)
    assert np.allclose(m["extinction"], 2.5)
    assert m["anisotropy"] == pytest.approx(-0.2)


@pytest.mark.parametrize("tilt", [0.0, 1e-9, 1e-6, 1e-3, 0.02])
def test_sun_at_grazing_angles_is_stable(tilt):
    """A sun skimming a face of the grid (and exactly along it): the transmittance stays in
    [0, 1], finite, and changes continuously with the angle."""
    n = 24
    ext = np.full((n, n, n), 4.0, np.float32)
    zeros = np.zeros((n, n, n, 3), np.float32)
    m = np.eye(3) * 0.1

    def trans(t):
        d = np.array([math.cos(t), 0.0, -math.sin(t)])
        return rayvolume_core.build(ext, zeros, direction=d, index_to_world=m, interpolation="cubic")[1]
    t = trans(tilt)
    assert np.all(np.isfinite(t)) and t.min() >= 0.0 and t.max() <= 1.0 + 1e-6
    # Along x the medium is uniform: T = exp(-0.4 i - 0.2) for an axis-aligned sun (the trilinear
    # medium, zero outside, ramps up over the half voxel before the first centre: 0.2 more).
    ref = np.exp(-0.4 * np.arange(n) - 0.2)[:, None, None]
    assert np.abs(t - ref).max() < 0.02 + 2.0 * tilt
    assert np.abs(trans(tilt) - trans(tilt + 1e-4)).max() < 1e-2


@pytest.mark.parametrize("where", ["voxel centre", "between voxels"])
def test_point_light_inside_a_dense_volume_is_stable(where):
    n = 20
    ext = np.full((n, n, n), 60.0, np.float32)        # optical depth 6 per voxel
    a2w = np.diag([0.1, 0.1, 0.1, 1.0])
    p = np.array([1.0, 1.0, 1.0]) if where == "voxel centre" else np.array([1.0312, 0.987, 1.05])
    li = lighting.Light("P", "POINT", (50.0,) * 3, position=tuple(p))
    view = lighting.transmittance_request(li, a2w)
    _, t = rayvolume_core.build(ext, np.zeros((n, n, n, 3), np.float32), interpolation="cubic", **view)
    assert np.all(np.isfinite(t)) and t.min() >= 0.0 and t.max() <= 1.0 + 1e-6
    pos = lighting.voxel_centres((n, n, n), a2w)
    add = lighting.in_scattered(ext * 0.8, 0.7, [(li, t)], pos, 0.1, eye=(5.0, -3.0, 1.0))
    assert np.all(np.isfinite(add)) and add.min() >= 0.0
    near = np.unravel_index(np.argmin(np.linalg.norm(pos - p, axis=-1)), (n, n, n))
    assert add[near].max() == add.max()           # brightest at the light, bounded there
    assert add.max() < 0.8 * 60 * 50 * lighting.hg_phase(1.0, 0.7) * lighting.falloff(0.0, 0.0, True, 0.1) * 1.001
