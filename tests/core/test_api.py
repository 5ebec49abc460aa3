"""Bad input gives a ValueError or TypeError naming the argument, never a crash."""
import math

import numpy as np
import pytest

import rayvolume_core as rc

EXT = np.full((4, 5, 6), 0.1, np.float32)
EMI = np.full((4, 5, 6, 3), 0.2, np.float32)


def call(ext=EXT, emi=EMI, **kw):
    if "direction" not in kw:
        kw.setdefault("eye", (1.5, 2.0, 2.5))
    return rc.build(ext, emi, **kw)


def test_outputs_have_documented_shapes_and_dtypes():
    c, t = call()
    assert c.shape == (4, 5, 6, 3) and c.dtype == np.float32
    assert t.shape == (4, 5, 6) and t.dtype == np.float32
    c, t = rc.build_exact(EXT, EMI, direction=(0, 0, 1))
    assert c.shape == (4, 5, 6, 3) and t.shape == (4, 5, 6)


@pytest.mark.parametrize(
    "kwargs, exc, word",
    [
        (dict(ext=EXT.astype(np.float64)), TypeError, "extinction"),
        (dict(emi=EMI.astype(np.float16)), TypeError, "emission"),
        (dict(ext=EXT.tolist()), TypeError, "extinction"),
        (dict(ext=EXT[:2].copy()), ValueError, "emission"),
        (dict(ext=EXT[::2]), ValueError, "contiguous"),
        (dict(ext=np.asfortranarray(np.full((4, 5, 6), 0.1, np.float32))), ValueError, "extinction"),
        (dict(emi=np.full((4, 5, 6, 4), 0.1, np.float32)), ValueError, "emission"),
        (dict(emi=np.full((4, 5, 6), 0.1, np.float32)), ValueError, "emission"),
        (dict(ext=np.full((4, 5), 0.1, np.float32)), ValueError, "extinction"),
        (dict(emi=np.full((4, 5, 7, 3), 0.1, np.float32)), ValueError, "emission"),
        (dict(ext=np.zeros((0, 5, 6), np.float32), emi=np.zeros((0, 5, 6, 3), np.float32)), ValueError,
         "extinction"),
        (dict(interpolation="quadratic"), ValueError, "interpolation"),
        (dict(subgrid=2), ValueError, "subgrid"),
        (dict(subgrid=True), ValueError, "subgrid"),
        (dict(threads=-1), ValueError, "threads"),
        (dict(eye=(1.0, math.nan, 2.0)), ValueError, "eye"),
        (dict(eye=(1.0, math.inf, 2.0)), ValueError, "eye"),
        (dict(eye=(1.0, 2.0)), ValueError, "eye"),
        (dict(eye="abc"), TypeError, "eye"),
        (dict(eye=None, direction=(0.0, 0.0, 0.0)), ValueError, "direction"),
        (dict(eye=None, direction=(0.0, math.nan, 1.0)), ValueError, "direction"),
        (dict(eye=(1.0, 1.0, 1.0), direction=(0.0, 0.0, 1.0)), ValueError, "exactly one"),
        (dict(eye=None), ValueError, "exactly one"),
        (dict(index_to_world=np.zeros((3, 3))), ValueError, "index_to_world"),
        (dict(index_to_world=[[1, 0, 0], [0, 1, 0], [1, 0, 0]]), ValueError, "index_to_world"),
        (dict(index_to_world=np.eye(2)), ValueError, "index_to_world"),
        (dict(index_to_world=np.diag([1.0, np.nan, 1.0])), ValueError, "index_to_world"),
        (dict(clip_start=-1.0), ValueError, "clip_start"),
        (dict(clip_start=2.0, clip_end=1.0), ValueError, "clip_end"),
    ],
)
def test_bad_arguments_are_named(kwargs, exc, word):
    kw = dict(kwargs)
    ext = kw.pop("ext", EXT)
    emi = kw.pop("emi", EMI)
    if "eye" not in kw and "direction" not in kw:
        kw["eye"] = (1.5, 2.0, 2.5)
    if kw.get("eye", 0) is None:
        kw.pop("eye")
    with pytest.raises(exc, match=word):
        rc.build(ext, emi, **kw)


@pytest.mark.parametrize("value", [np.nan, np.inf, -0.5])
def test_bad_extinction_values_are_reported_with_the_voxel(value):
    ext = EXT.copy()
    ext[2, 3, 4] = value
    with pytest.raises(ValueError, match=r"extinction.*\(2, 3, 4\)"):
        rc.build(ext, EMI, eye=(0, 0, 0))
    with pytest.raises(ValueError, match="extinction"):
        rc.build_exact(ext, EMI, eye=(0, 0, 0))


def test_first_bad_voxel_in_memory_order_is_reported_whatever_the_build_order():
    """The linear build fills and checks the grid slab by slab, starting at the eye: with the eye
    near the far end, the bad voxel it meets first is not the one to report."""
    ext = np.full((20, 6, 7), 0.1, np.float32)
    emi = np.zeros((20, 6, 7, 3), np.float32)
    ext[17, 3, 4] = np.nan
    ext[2, 1, 5] = -1.0
    emi[9, 0, 0, 1] = np.inf
    for method in [("linear", 1), ("cubic", 1), ("linear", 3)]:
        with pytest.raises(ValueError, match=r"extinction.*\(2, 1, 5\)"):
            rc.build(ext, emi, eye=(17.2, 3.1, 4.4), interpolation=method[0], subgrid=method[1])


@pytest.mark.parametrize("value", [np.nan, np.inf, -1.0])
def test_bad_emission_values_are_reported(value):
    emi = EMI.copy()
    emi[1, 1, 1, 2] = value
    with pytest.raises(ValueError, match=r"emission.*\(1, 1, 1\)"):
        rc.build(EXT, emi, eye=(0, 0, 0))


def test_low_level_entry_checks_buffers_itself():
    """The C entry point validates on its own: calling it wrongly raises, it does not crash."""
    col = np.empty((4, 5, 6, 3), np.float32)
    tra = np.empty((4, 5, 6), np.float32)
    ident = [1, 0, 0, 0, 1, 0, 0, 0, 1]
    args = [EXT, EMI, col, tra, (1, 1, 1), False, ident, 0, 1, True, 1, 0.0, 1e300, False]
    rc._core._build(*args)
    bad = list(args)
    bad[0] = EXT.astype(np.float64)
    with pytest.raises(TypeError, match="extinction"):
        rc._core._build(*bad)
    bad = list(args)
    bad[2] = np.empty((4, 5, 6, 3), np.float32)[::-1]
    with pytest.raises(ValueError, match="color_out"):
        rc._core._build(*bad)
    bad = list(args)
    ro = np.empty((4, 5, 6), np.float32)
    ro.flags.writeable = False
    bad[3] = ro
    with pytest.raises(ValueError, match="transmittance_out"):
        rc._core._build(*bad)
    bad = list(args)
    bad[6] = [0] * 9
    with pytest.raises(ValueError, match="index_to_world"):
        rc._core._build(*bad)
    bad = list(args)
    bad[4] = (1, float("nan"), 1)
    with pytest.raises(ValueError, match="eye"):
        rc._core._build(*bad)
    bad = list(args)
    bad[7] = 5
    with pytest.raises(ValueError, match="interpolation"):
        rc._core._build(*bad)


def test_atlas_entry_checks_buffers_as_build_does():
    """_pack_atlas (the add-on's per-frame atlas) takes the same float32 checks as _build: dtype a
    TypeError, layout or a read-only output a ValueError, each naming the argument."""
    col = np.zeros((4, 5, 6, 3), np.float32)
    tra = np.ones((4, 5, 6), np.float32)
    out = np.empty((2 * 5, 2 * 6, 4), np.float32)      # 4 tiles in 2 columns
    rc._core._pack_atlas(col, tra, out, 2, 1.0)
    assert np.array_equal(out[..., 3], np.ones((10, 12), np.float32))
    with pytest.raises(TypeError, match="color"):
        rc._core._pack_atlas(col.astype(np.float64), tra, out, 2, 1.0)
    with pytest.raises(TypeError, match="transmittance"):
        rc._core._pack_atlas(col, tra.astype(np.float16), out, 2, 1.0)
    with pytest.raises(ValueError, match="color"):
        rc._core._pack_atlas(col[::-1], tra, out, 2, 1.0)
    ro = out.copy()
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="out"):
        rc._core._pack_atlas(col, tra, ro, 2, 1.0)


def test_rgb_extinction_gives_rgb_transmittance():
    ext = np.stack([EXT, 2 * EXT, 0 * EXT], -1)
    c, t = rc.build(ext, EMI, eye=(1.5, 2.0, 2.5))
    assert t.shape == (4, 5, 6, 3)
    for ch in range(3):
        c1, t1 = rc.build(np.ascontiguousarray(ext[..., ch]), EMI, eye=(1.5, 2.0, 2.5))
        np.testing.assert_array_equal(t[..., ch], t1)
        np.testing.assert_array_equal(c[..., ch], c1[..., ch])
    assert np.all(t[..., 2] == 1.0)
