"""Pure logic (no bpy needed, though it runs in the same session): camera maths, atlas, materials."""
import numpy as np
import pytest

from addon.logic import atlas, blackbody, camera_math, core_call, material_eval


def rot(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(4)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def test_eye_in_index_space_round_trips():
    obj = camera_math.translation((3, -2, 5)) @ rot(2, 0.7) @ np.diag([2.0, 0.5, 1.5, 1.0])
    grid = np.diag([0.1, 0.1, 0.1, 1.0])
    a2w = camera_math.array_to_world(obj, grid, (10, -4, 7))
    cam = camera_math.translation((7, 8, -1)) @ rot(0, 0.3)
    v = camera_math.view_in_index_space(a2w, cam, orthographic=False)
    back = a2w @ np.r_[v["eye"], 1.0]
    assert np.allclose(back[:3], [7, 8, -1], atol=1e-9)
    assert np.allclose(v["index_to_world"], a2w[:3, :3])


def test_orthographic_direction_is_camera_minus_z():
    a2w = camera_math.array_to_world(rot(1, 0.4) @ np.diag([1, 2, 3, 1.0]), np.eye(4), (0, 0, 0))
    cam = rot(0, 0.5)
    d = camera_math.view_in_index_space(a2w, cam, orthographic=True)["direction"]
    world = a2w[:3, :3] @ d
    assert np.allclose(world / np.linalg.norm(world), -cam[:3, 2], atol=1e-12)


def test_far_from_origin_keeps_precision():
    """10^5 units away, the eye's fractional voxel position matches the same scene at the origin."""
    grid = np.diag([0.01, 0.01, 0.01, 1.0])
    near = camera_math.view_in_index_space(camera_math.array_to_world(np.eye(4), grid, (0, 0, 0)),
                                           camera_math.translation((0.123, 0.456, 0.789)), False)["eye"]
    off = 1e5
    far = camera_math.view_in_index_space(
        camera_math.array_to_world(camera_math.translation((off, off, off)), grid, (0, 0, 0)),
        camera_math.translation((off + 0.123, off + 0.456, off + 0.789)), False)["eye"]
    assert np.allclose(near, far, atol=1e-6)


@pytest.mark.parametrize("shape", [(5, 4, 7), (1, 3, 2), (6, 6, 1), (3, 8, 17)])
def test_atlas_sampling_is_trilinear_and_seam_free(shape):
    rng = np.random.default_rng(1)
    color = rng.random(shape + (3,), dtype=np.float32)
    trans = rng.random(shape, dtype=np.float32)
    lay = atlas.layout_for(shape)
    img = atlas.pack(color, trans, lay)
    assert img.shape == (lay.height, lay.width, 4)
    # Points everywhere inside, including exactly on tile boundaries and the grid's edges.
    n = np.array(shape) - 1
    pts = rng.random((400, 3)) * n
    pts = np.vstack([pts, np.floor(pts), n[None, :] * 1.0, np.zeros((1, 3))])
    c, t = atlas.sample(img, lay, pts)
    rgba = np.concatenate([color, trans[..., None]], axis=-1).astype(np.float64)
    # Direct trilinear interpolation of the voxel values.
    q = np.clip(pts, 0, n)
    lo = np.minimum(np.floor(q), np.maximum(n - 1, 0)).astype(int)
    lo = np.minimum(lo, np.maximum(np.array(shape) - 2, 0))
    f = q - lo
    ref = np.zeros((len(pts), 4))
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                idx = np.minimum(lo + [dx, dy, dz], n)
                w = np.prod(np.where([dx, dy, dz], f, 1 - f), axis=1)
                ref += w[:, None] * rgba[idx[:, 0], idx[:, 1], idx[:, 2]]
    assert np.allclose(c, ref[:, :3], atol=1e-6)
    assert np.allclose(t, ref[:, 3], atol=1e-6)


@pytest.mark.parametrize("shape", [(5, 4, 7), (1, 3, 2), (6, 6, 1), (3, 8, 17), (13, 6, 2)])
def test_atlas_packing_in_the_core_matches_numpy(shape):
    """core_call.pack_atlas (one C pass) writes the same texels as atlas.pack, unused tiles
    included, also into a reused buffer and with one transmittance for every voxel."""
    import rayvolume_core
    assert hasattr(rayvolume_core._core, "_pack_atlas")     # the C path is the one tested here
    rng = np.random.default_rng(2)
    color = rng.random(shape + (3,), dtype=np.float32)
    trans = rng.random(shape, dtype=np.float32)
    lay = atlas.layout_for(shape)
    ref = atlas.pack(color, trans, lay)
    buf = np.full((lay.height, lay.width, 4), 7.0, np.float32)
    assert core_call.pack_atlas(color, trans, lay, out=buf) is buf
    assert np.array_equal(buf, ref)
    assert np.array_equal(core_call.pack_atlas(color, 1.0, lay), atlas.pack(color, np.ones(shape, np.float32), lay))
    c, t = atlas.unpack(buf, lay)
    assert np.array_equal(c, color) and np.array_equal(t, trans)
    # Not C-contiguous (a broadcast grey colour): the numpy path, same result.
    grey = np.broadcast_to(trans[..., None], shape + (3,))
    assert np.array_equal(core_call.pack_atlas(grey, trans, lay), atlas.pack(grey, trans, lay))
    with pytest.raises(ValueError):
        rayvolume_core._core._pack_atlas(color, trans, buf[1:], lay.cols, 1.0)


def test_atlas_outside_is_empty():
    lay = atlas.layout_for((4, 4, 4))
    img = atlas.pack(np.ones((4, 4, 4, 3), np.float32), np.zeros((4, 4, 4), np.float32), lay)
    c, t = atlas.sample(img, lay, np.array([[-0.5, 1, 1], [1, 1, 3.5], [3.0005, 1, 1]]))
    assert np.allclose(c[:2], 0) and np.allclose(t[:2], 1)
    assert np.allclose(t[2], 0)   # within the epsilon: still inside


# -- material mapping --------------------------------------------------------------------------
def node(t, inputs=None, **props):
    return {"type": t, "props": props, "inputs": inputs or {}}


def link(n, s):
    return {"link": [n, s]}


def val(v):
    return {"value": v}


SHAPE = (2, 3, 4)
DENS = np.linspace(0, 2, 24).reshape(SHAPE).astype(np.float32)
TEMP = np.full(SHAPE, 1500.0, np.float32)


def run(nodes, grids=None):
    desc = {"output": "Out", "nodes": dict(nodes, Out=node("ShaderNodeOutputMaterial",
                                                        {"Volume": link("Shader", "Volume")}))}
    return material_eval.evaluate(desc, grids if grids is not None else {"density": DENS}, SHAPE), desc


def test_absorption_plus_emission_via_attribute_and_math():
    (ext, emi, col, warn), desc = run({
        "Attr": node("ShaderNodeAttribute", attribute_name="density"),
        "Mul": node("ShaderNodeMath", {"Value": link("Attr", "Fac"), "Value_001": val(3.0)}, operation="MULTIPLY"),
        "Abs": node("ShaderNodeVolumeAbsorption", {"Color": val([0, 0, 0, 1]), "Density": link("Mul", "Value")}),
        "Em": node("ShaderNodeEmission", {"Color": val([0.5, 0.25, 1.0, 1]), "Strength": link("Attr", "Fac")}),
        "Shader": node("ShaderNodeAddShader", {"Shader": link("Abs", "Volume"), "Shader_001": link("Em", "Emission")}),
    })
    assert material_eval.required_grids(desc) == {"density"}
    assert np.allclose(ext, 3 * DENS, rtol=1e-6)
    assert np.allclose(emi, DENS[..., None] * [0.5, 0.25, 1.0], rtol=1e-6)
    assert not col and warn == []


def test_coloured_absorption_is_grey_with_warning():
    (ext, emi, col, warn), _ = run({
        "Shader": node("ShaderNodeVolumeAbsorption", {"Color": val([1, 0, 0, 1]), "Density": val(2.0)}),
    })
    assert col and any("coloured" in w for w in warn)
    assert np.allclose(ext, 2.0 * (0.7152 + 0.0722))


def test_principled_volume_density_attribute_absorption_emission():
    (ext, emi, col, warn), desc = run({"Shader": node("ShaderNodeVolumePrincipled", {
        "Color": val([0.0, 0.0, 0.0, 1]), "Density": val(4.0), "Density Attribute": val("density"),
        "Absorption Color": val([0, 0, 0, 1]), "Emission Strength": val(2.0),
        "Emission Color": val([1, 0.5, 0.25, 1]), "Blackbody Intensity": val(0.0)})})
    assert material_eval.required_grids(desc) == {"density"}
    assert np.allclose(ext, 4 * DENS, rtol=1e-6)
    assert np.allclose(emi, np.broadcast_to([2, 1, 0.5], SHAPE + (3,)))
    assert warn == []


def test_principled_scattering_is_reported_as_absorption():
    (ext, emi, col, warn), _ = run({"Shader": node("ShaderNodeVolumePrincipled", {
        "Color": val([0.5, 0.5, 0.5, 1]), "Density": val(1.0), "Density Attribute": val("density"),
        "Absorption Color": val([0, 0, 0, 1])})})
    # Cycles: extinction = (scatter + (1 - scatter)(1 - sqrt(absorption colour))) * density = density.
    assert np.allclose(ext, DENS, rtol=1e-6)
    assert any("scattering" in w for w in warn)


def test_principled_blackbody_from_temperature_grid():
    (ext, emi, col, warn), desc = run({"Shader": node("ShaderNodeVolumePrincipled", {
        "Color": val([0, 0, 0, 1]), "Density": val(1.0), "Density Attribute": val("density"),
        "Blackbody Intensity": val(1.0), "Temperature": val(1.0),
        "Temperature Attribute": val("temperature"), "Blackbody Tint": val([1, 1, 1, 1])})},
        grids={"density": DENS, "temperature": TEMP})
    assert material_eval.required_grids(desc) == {"density", "temperature"}
    colour = blackbody.normalised_rgb(1500.0)
    assert abs(colour @ material_eval.LUMINANCE - 1.0) < 1e-9 and colour[2] < 0   # out of gamut, as Cycles
    # Stefan-Boltzmann scaled as Cycles does: 1.80493573e-14 * T^4, luminance-normalised colour,
    # emission clamped to >= 0 (the negative blue).
    assert np.allclose(emi, 1.80493573e-14 * 1500.0 ** 4 * np.maximum(colour, 0.0), rtol=1e-3)
    assert np.all(emi[..., 0] > emi[..., 2])   # 1500 K is red


def test_unsupported_node_named_in_warning():
    (ext, emi, col, warn), _ = run({
        "Noise": node("ShaderNodeTexNoise"),
        "Shader": node("ShaderNodeVolumeAbsorption", {"Color": val([0, 0, 0, 1]), "Density": link("Noise", "Fac")}),
    })
    assert any("'Noise'" in w for w in warn)
    assert np.allclose(ext, 0)


def test_missing_grid_warns():
    (ext, emi, col, warn), _ = run({
        "Attr": node("ShaderNodeAttribute", attribute_name="smoke"),
        "Shader": node("ShaderNodeVolumeAbsorption", {"Color": val([0, 0, 0, 1]), "Density": link("Attr", "Fac")}),
    })
    assert any("'smoke'" in w for w in warn)


def test_mix_shader_weights():
    (ext, emi, col, warn), _ = run({
        "A": node("ShaderNodeVolumeAbsorption", {"Color": val([0, 0, 0, 1]), "Density": val(2.0)}),
        "E": node("ShaderNodeEmission", {"Color": val([1, 1, 1, 1]), "Strength": val(4.0)}),
        "Shader": node("ShaderNodeMixShader", {"Fac": val(0.25), "Shader": link("A", "Volume"),
                                                "Shader_001": link("E", "Emission")}),
    })
    assert np.allclose(ext, 1.5) and np.allclose(emi, 1.0)


@pytest.mark.parametrize("colour", [[0.6, 0.5, 0.4], [0.7, 0.7, 0.7]])
def test_emission_from_a_field_grey_and_coloured(colour):
    """The per-channel (coloured) and one-channel (grey) emission paths, Emission and Principled
    (with blackbody on top of a varying strength), against the plain formula; outputs are new
    C-contiguous float32 arrays, never the grid itself (x * 1 is not copied on the way)."""
    signed = DENS - 0.5                     # negative parts: clamped to 0 at the end
    (ext, emi, col, warn), _ = run({
        "Attr": node("ShaderNodeAttribute", attribute_name="density"),
        "One": node("ShaderNodeMath", {"Value": link("Attr", "Fac"), "Value_001": val(1.0)}, operation="MULTIPLY"),
        "Abs": node("ShaderNodeVolumeAbsorption", {"Color": val([0, 0, 0, 1]), "Density": link("One", "Value")}),
        "Em": node("ShaderNodeEmission", {"Color": val(colour + [1]), "Strength": link("One", "Value")}),
        "Shader": node("ShaderNodeAddShader", {"Shader": link("Abs", "Volume"), "Shader_001": link("Em", "Emission")}),
    }, grids={"density": signed})
    assert np.array_equal(ext, np.maximum(signed, 0))
    assert np.allclose(emi, np.maximum(signed[..., None] * np.float32(colour), 0), rtol=1e-6, atol=0)
    for a in (ext, emi):
        assert a.dtype == np.float32 and a.flags.c_contiguous and not np.shares_memory(a, signed)
    principled = {"Color": val([0, 0, 0, 1]), "Density": val(1.0), "Density Attribute": val("density"),
                  "Emission Color": val(colour + [1]), "Temperature": val(1.0),
                  "Temperature Attribute": val("temperature"), "Blackbody Tint": val([1, 1, 0, 1])}
    grids = {"density": DENS, "temperature": TEMP, "s": signed}     # (no blue: 1500 K's is negative)
    strength = {"Attr": node("ShaderNodeAttribute", attribute_name="s")}

    def emission(**inputs):
        return run(dict(strength, Shader=node("ShaderNodeVolumePrincipled", dict(principled, **inputs))),
                   grids=grids)[0][1]
    both = emission(**{"Emission Strength": link("Attr", "Fac"), "Blackbody Intensity": val(1.0)})
    light = emission(**{"Emission Strength": link("Attr", "Fac"), "Blackbody Intensity": val(0.0)})
    fire = emission(**{"Emission Strength": val(0.0), "Blackbody Intensity": val(1.0)})
    assert np.allclose(light, np.maximum(signed, 0)[..., None] * np.float32(colour), rtol=1e-6)
    assert np.allclose(both, light + fire, rtol=1e-5)
