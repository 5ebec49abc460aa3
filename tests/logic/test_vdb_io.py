"""addon/logic/vdb_io: the pure-Python OpenVDB reader/writer used where bpy has no openvdb (4.2),
checked against itself on plain CPython (against Blender and OpenVDB: tests/addon/test_vdb_blender.py)."""
import numpy as np
import pytest

from addon.logic import vdb_io
from tests.helpers import active_box, sparse_grid


@pytest.mark.parametrize("kind,compression,ijk", [
    ("float", "zip", (0, 0, 0)),
    ("float", "none", (-13, 5, -300)),
    ("double", "zip", (4090, -4101, 7)),      # crosses root-node (4096) and internal (128) borders
    ("vec3s", "zip", (-4, -4, 120)),
    ("vec3s", "none", (3, 0, -1)),
])
def test_round_trip_with_itself(tmp_path, kind, compression, ijk):
    a, keep = sparse_grid((19, 23, 13), 7, vec=kind == "vec3s",
                      dtype=np.float64 if kind == "double" else np.float32)
    m = np.array([[0.2, 0.05, 0, 1.0], [0, 0.3, 0, -2.0], [0.01, 0, 0.25, 0.5], [0, 0, 0, 1]])
    grids = [vdb_io.Grid.from_dense("a", a, ijk=ijk, matrix=m),
             vdb_io.Grid.from_dense("b", a[..., 0] if a.ndim == 4 else a, ijk=ijk, voxel_size=0.125)]
    assert grids[0].value_type == kind
    path = vdb_io.write(tmp_path / "t.vdb", grids, compression=compression)
    back = vdb_io.read(path)
    assert set(back) == {"a", "b"}
    g = back["a"]
    assert g.value_type == kind and np.allclose(g.matrix, m)
    assert np.allclose(back["b"].matrix, np.diag([0.125] * 3 + [1]))
    assert g.active_voxel_count() == int(keep.sum())
    lo, hi = g.active_bbox()
    assert (tuple(lo), tuple(hi)) == active_box(keep, ijk)
    assert np.array_equal(g.to_dense(ijk, a.shape[:3], a.dtype), a)
    # A box larger than the tree is background outside it.
    big = g.to_dense(np.asarray(ijk) - 2, np.asarray(a.shape[:3]) + 4, a.dtype)
    assert np.array_equal(big[2:-2, 2:-2, 2:-2], a) and big.sum() == pytest.approx(a.sum())
    # Only the asked-for grids are read.
    assert set(vdb_io.read(path, ["b"])) == {"b"}
    assert [n for n, _, _ in vdb_io.read_header(path)[1]] == ["a", "b"]


def test_bad_input_raises_naming_it(tmp_path):
    bad = tmp_path / "bad.vdb"
    bad.write_bytes(b"not a vdb file at all")
    with pytest.raises(vdb_io.VDBError, match="bad.vdb"):
        vdb_io.read(bad)
    path = vdb_io.write(tmp_path / "t.vdb", [vdb_io.Grid.from_dense("density", np.ones((2, 2, 2)))])
    with pytest.raises(vdb_io.VDBError, match="temperature"):
        vdb_io.read(path, ["temperature"])
    with pytest.raises(vdb_io.VDBError, match="array"):
        vdb_io.Grid.from_dense("x", np.ones((2, 2)))
    with pytest.raises(vdb_io.VDBError, match="compression"):
        vdb_io.write(tmp_path / "u.vdb", [], compression="lzma")
    truncated = tmp_path / "cut.vdb"
    truncated.write_bytes(open(path, "rb").read()[:200])
    with pytest.raises(vdb_io.VDBError, match="cut.vdb"):
        vdb_io.read(truncated)


def test_internal_node_without_tiles(tmp_path):
    """A 128^3 block fills one level-1 internal node with 4096 leaves: no tile left in it."""
    a = np.linspace(0.5, 1.5, 128 ** 3, dtype=np.float32).reshape(128, 128, 128)
    path = vdb_io.write(tmp_path / "full.vdb", [vdb_io.Grid.from_dense("density", a, ijk=(-128, 0, 128))])
    g = vdb_io.read(path)["density"]
    assert len(g.leaf_origins) == 4096 and g.active_voxel_count() == a.size
    assert np.array_equal(g.to_dense((-128, 0, 128), a.shape), a)
