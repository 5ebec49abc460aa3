"""OpenVDB files <-> numpy in pure Python, for Blenders whose bpy ships no openvdb module (4.2).

Covers what Blender writes (Volume.grids.save, cached simulations) and reads: file format 222-224,
float / double / vec3s grids (also saved as half floats) on the standard 5-4-3 tree, compression
none, zip (zlib) and blosc (LZ4 codec, decoded here in Python, so no extra package is needed), and
the linear transforms (scale, scale+translate, translation, affine, unitary). The writer writes zip
with active-mask compression, leaves only, a uniform-scale or affine map. Other grid types in a
file are skipped (their end offset is in the file), asking for one raises VDBError.

Format reference: OpenVDB io/Archive.cc, io/GridDescriptor.cc, io/Compression.h, tree/RootNode.h,
tree/InternalNode.h, tree/LeafNode.h, math/Maps.h (all little endian).
"""
import io
import struct
import uuid
import zlib

import numpy as np

MAGIC = 0x56444220
FILE_VERSION = 224          # what OpenVDB 10-12 (Blender 4.2-5.0) write
MIN_FILE_VERSION = 222      # per-grid compression flags and per-node mask metadata
COMPRESS_ZIP, COMPRESS_ACTIVE_MASK, COMPRESS_BLOSC = 0x1, 0x2, 0x4
# Per-node metadata byte of io::writeCompressedValues.
(NO_MASK_OR_INACTIVE_VALS, NO_MASK_AND_MINUS_BG, NO_MASK_AND_ONE_INACTIVE_VAL, MASK_AND_NO_INACTIVE_VALS,
 MASK_AND_ONE_INACTIVE_VAL, MASK_AND_TWO_INACTIVE_VALS, NO_MASK_AND_ALL_VALS) = range(7)
# Tree levels below the root: (log2 dim, log2 of the child's total extent).
LEVELS = ((5, 7), (4, 3), (3, 0))
VALUE_TYPES = {"float": (np.float32, 1), "double": (np.float64, 1), "vec3s": (np.float32, 3)}
HALF_SUFFIX = "_HalfFloat"


class VDBError(ValueError):
    pass


class Grid:
    """One grid: leaves (origins (N,3) int, values (N,8,8,8[,3]), active masks (N,8,8,8)),
    tiles [(origin, extent, value, active)], background, name, value_type, matrix (4x4, index ->
    object space, column vectors) and metadata."""

    def __init__(self, name, value_type="float", background=0.0, matrix=None, metadata=None):
        if value_type not in VALUE_TYPES:
            raise VDBError(f"value_type: {value_type!r} is not one of {sorted(VALUE_TYPES)}")
        self.name, self.value_type = name, value_type
        dtype, ch = VALUE_TYPES[value_type]
        self.background = np.broadcast_to(np.asarray(background, dtype), (ch,) if ch > 1 else ()).copy()
        self.matrix = np.eye(4) if matrix is None else np.asarray(matrix, float)
        self.metadata = dict(metadata or {})
        self.leaf_origins = np.zeros((0, 3), np.int64)
        self.leaf_values = np.zeros((0, 8, 8, 8) + ((ch,) if ch > 1 else ()), dtype)
        self.leaf_masks = np.zeros((0, 8, 8, 8), bool)
        self.tiles = []

    @property
    def channels(self):
        return VALUE_TYPES[self.value_type][1]

    @classmethod
    def from_dense(cls, name, array, ijk=(0, 0, 0), voxel_size=1.0, matrix=None, tolerance=0.0,
                   background=0.0, allow_nonfinite=False):
        """array (nx,ny,nz) or (nx,ny,nz,3): voxel (i,j,k) gets grid index ijk+(i,j,k); voxels within
        tolerance of the background are inactive (as openvdb's copyFromArray). Non-finite values
        are refused unless allow_nonfinite (a file as a broken simulation writes it, for tests); they
        are then active, as in openvdb."""
        a = np.asarray(array)
        if a.ndim == 4 and a.shape[3] == 3:
            vt = "vec3s"
        elif a.ndim == 3:
            vt = "double" if a.dtype == np.float64 else "float"
        else:
            raise VDBError(f"array: need shape (nx,ny,nz) or (nx,ny,nz,3), got {a.shape}")
        if not allow_nonfinite and not np.all(np.isfinite(a)):
            raise VDBError(f"array: grid {name!r} has non-finite values")
        if matrix is None:
            matrix = np.diag([float(voxel_size)] * 3 + [1.0])
        g = cls(name, vt, background, matrix)
        dtype, ch = VALUE_TYPES[vt]
        a = a.astype(dtype, copy=False)
        diff = np.abs(a - g.background)
        active = (diff.max(axis=3) if ch > 1 else diff) > tolerance
        if allow_nonfinite:     # NaN compares false above
            active |= ~np.isfinite(a).all(axis=3) if ch > 1 else ~np.isfinite(a)
        ijk = np.asarray(ijk, np.int64)
        lo = (ijk // 8) * 8
        hi = -((-(ijk + a.shape[:3])) // 8) * 8
        n = (hi - lo) // 8
        pad = tuple(int(x) for x in (hi - lo)) + a.shape[3:]
        vals = np.empty(pad, dtype)
        vals[...] = g.background
        mask = np.zeros(pad[:3], bool)
        s = tuple(slice(int(o), int(o) + m) for o, m in zip(ijk - lo, a.shape[:3]))
        vals[s] = np.where(active[..., None] if ch > 1 else active, a, g.background)
        mask[s] = active
        blocks = mask.reshape(n[0], 8, n[1], 8, n[2], 8).transpose(0, 2, 4, 1, 3, 5)
        keep = blocks.reshape(len(blocks.reshape(-1, 512)), 512).any(axis=1)
        idx = np.argwhere(keep.reshape(tuple(n)))           # lexicographic x, y, z
        g.leaf_origins = lo + 8 * idx
        g.leaf_masks = blocks[idx[:, 0], idx[:, 1], idx[:, 2]]
        vb = vals.reshape((n[0], 8, n[1], 8, n[2], 8) + a.shape[3:])
        vb = vb.transpose((0, 2, 4, 1, 3, 5) + ((6,) if ch > 1 else ()))
        g.leaf_values = np.ascontiguousarray(vb[idx[:, 0], idx[:, 1], idx[:, 2]])
        return g

    def active_voxel_count(self):
        return int(self.leaf_masks.sum()) + sum(e ** 3 for _, e, _, act in self.tiles if act)

    def active_bbox(self):
        """(lo, hi) inclusive grid indices of the active voxels and tiles, or None if none."""
        los, his = [], []
        if len(self.leaf_origins):
            m = self.leaf_masks
            has = m.any(axis=(1, 2, 3))
            if has.any():
                o, m = self.leaf_origins[has], m[has]
                ext = [m.any(axis=tuple(a for a in (1, 2, 3) if a != ax + 1)) for ax in range(3)]
                first = np.stack([e.argmax(axis=1) for e in ext], axis=1)
                last = np.stack([7 - e[:, ::-1].argmax(axis=1) for e in ext], axis=1)
                los.append((o + first).min(axis=0))
                his.append((o + last).max(axis=0))
        for origin, extent, _, act in self.tiles:
            if act:
                los.append(np.asarray(origin))
                his.append(np.asarray(origin) + extent - 1)
        if not los:
            return None
        return np.min(los, axis=0).astype(int), np.max(his, axis=0).astype(int)

    def to_dense(self, lo, shape, dtype=np.float32):
        """Values over the box starting at grid index lo (the background outside the tree)."""
        lo = np.asarray(lo, np.int64)
        shape = tuple(int(s) for s in shape)
        ch = self.channels
        out = np.empty(shape + ((ch,) if ch > 1 else ()), dtype)
        out[...] = self.background
        hi = lo + shape
        for origin, extent, value, _ in self.tiles:
            self._paste(out, lo, hi, np.asarray(origin), extent, value)
        for origin, values in zip(self.leaf_origins, self.leaf_values):
            self._paste(out, lo, hi, origin, 8, values)
        return out

    @staticmethod
    def _paste(out, lo, hi, origin, extent, values):
        a = np.maximum(origin, lo)
        b = np.minimum(origin + extent, hi)
        if np.any(a >= b):
            return
        dst = tuple(slice(int(x - y), int(z - y)) for x, z, y in zip(a, b, lo))
        if np.ndim(values) >= 3:
            values = values[tuple(slice(int(x - y), int(z - y)) for x, z, y in zip(a, b, origin))]
        out[dst] = values

    def index_to_world(self, ijk):
        return (self.matrix @ np.append(np.asarray(ijk, float), 1.0))[:3]

    def voxel_size(self):
        return np.linalg.norm(self.matrix[:3, :3], axis=0)


# ---------------------------------------------------------------- reading


class _Reader:
    def __init__(self, data, path):
        self.b, self.p, self.path = data, 0, path

    def take(self, n):
        if self.p + n > len(self.b):
            raise VDBError(f"{self.path}: the file ends early (truncated or not a VDB file)")
        v = self.b[self.p:self.p + n]
        self.p += n
        return v

    def unpack(self, fmt):
        return struct.unpack("<" + fmt, self.take(struct.calcsize("<" + fmt)))

    def u32(self):
        return self.unpack("I")[0]

    def string(self):
        return bytes(self.take(self.u32())).decode("utf-8", "replace")

    def array(self, dtype, count):
        dt = np.dtype(dtype).newbyteorder("<")
        return np.frombuffer(self.take(dt.itemsize * count), dt).copy()


def _read_metamap(r):
    meta = {}
    for _ in range(r.u32()):
        name, typ = r.string(), r.string()
        raw = r.take(r.u32())
        fmt = {"bool": "?", "int32": "i", "int64": "q", "float": "f", "double": "d",
               "vec3i": "3i", "vec3s": "3f", "vec3d": "3d"}.get(typ)
        if typ == "string":
            meta[name] = bytes(raw).decode("utf-8", "replace")
        elif fmt and struct.calcsize("<" + fmt) == len(raw):
            v = struct.unpack("<" + fmt, raw)
            meta[name] = v if len(v) > 1 else v[0]
        else:
            meta[name] = (typ, bytes(raw))
    return meta


def _read_transform(r):
    typ = r.string()
    vec = lambda: np.array(r.unpack("3d"))
    m = np.eye(4)
    if typ in ("UniformScaleMap", "ScaleMap"):
        scale = vec()
        for _ in range(4):
            vec()                                   # voxel size and cached inverses
        m[:3, :3] = np.diag(scale)
    elif typ in ("UniformScaleTranslateMap", "ScaleTranslateMap"):
        t, scale = vec(), vec()
        for _ in range(4):
            vec()
        m[:3, :3], m[:3, 3] = np.diag(scale), t
    elif typ == "TranslationMap":
        m[:3, 3] = vec()
    elif typ in ("AffineMap", "UnitaryMap"):
        m = np.array(r.unpack("16d")).reshape(4, 4).T   # stored for row vectors
    else:
        raise VDBError(f"{r.path}: grid transform {typ!r} is not supported (only linear maps)")
    return m


def _lz4_length(src, i, length):
    """A length field of 15 continues in the following bytes, each adding up to 255.
    -> (length, next index)."""
    if length == 15:
        while True:
            b = src[i]
            i += 1
            length += b
            if b != 255:
                break
    return length, i


def _lz4_block(src, size):
    """Decode one LZ4 block (the codec OpenVDB asks blosc for)."""
    dst = bytearray()
    i, n = 0, len(src)
    while i < n:
        token = src[i]
        i += 1
        lit, i = _lz4_length(src, i, token >> 4)
        dst += src[i:i + lit]
        i += lit
        if i >= n:
            break
        off = src[i] | (src[i + 1] << 8)
        i += 2
        ml, i = _lz4_length(src, i, token & 15)
        ml += 4
        start = len(dst) - off
        if off <= 0 or start < 0:
            raise VDBError("corrupt LZ4 block")
        if off >= ml:
            dst += dst[start:start + ml]
        else:
            pat = bytes(dst[start:])
            dst += (pat * (ml // off + 1))[:ml]
    if len(dst) != size:
        raise VDBError(f"LZ4 block decoded to {len(dst)} bytes, expected {size}")
    return dst


def _blosc_decompress(buf, path):
    if len(buf) < 16:
        raise VDBError(f"{path}: corrupt blosc chunk")
    flags, typesize = buf[2], buf[3]
    nbytes, blocksize, _ = struct.unpack_from("<III", buf, 4)
    if flags & 0x02:                                   # stored uncompressed
        return bytes(buf[16:16 + nbytes])
    codec = flags >> 5
    if codec != 1 or flags & 0x04:
        name = {0: "blosclz", 1: "lz4", 2: "snappy", 3: "zlib", 4: "zstd"}.get(codec, str(codec))
        raise VDBError(f"{path}: blosc codec {name}{' with bitshuffle' if flags & 0x04 else ''} "
                       "is not supported here (only lz4, which OpenVDB writes)")
    nblocks = -(-nbytes // blocksize) if nbytes else 0
    starts = struct.unpack_from(f"<{nblocks}i", buf, 16)
    out = bytearray()
    for k, s in enumerate(starts):
        bsize = blocksize if (k < nblocks - 1 or nbytes % blocksize == 0) else nbytes % blocksize
        leftover = bsize != blocksize
        split = (not flags & 0x10 and typesize <= 16 and bsize // typesize >= 128 and not leftover)
        nsplits = typesize if split else 1
        neblock = bsize // nsplits
        block = bytearray()
        for _ in range(nsplits):
            cb = struct.unpack_from("<i", buf, s)[0]
            s += 4
            part = buf[s:s + cb]
            s += cb
            block += part if cb == neblock else _lz4_block(part, neblock)
        if flags & 0x01 and typesize > 1:              # byte shuffle
            q = bsize // typesize
            body = np.frombuffer(bytes(block[:q * typesize]), np.uint8).reshape(typesize, q).T
            block = bytearray(body.tobytes()) + block[q * typesize:]
        out += block
    return bytes(out)


def _read_data(r, dtype, count, compression):
    """io::readData: one node's values, zip- or blosc-compressed (int64 size first) or raw."""
    dt = np.dtype(dtype).newbyteorder("<")
    nbytes = dt.itemsize * count
    if compression & (COMPRESS_BLOSC | COMPRESS_ZIP):
        size = r.unpack("q")[0]
        if size <= 0:
            raw = r.take(-size)
        elif compression & COMPRESS_BLOSC:
            raw = _blosc_decompress(r.take(size), r.path)
        else:
            raw = zlib.decompress(r.take(size))
        if len(raw) != nbytes:
            raise VDBError(f"{r.path}: a node holds {len(raw)} bytes, expected {nbytes}")
    else:
        raw = r.take(nbytes)
    return np.frombuffer(raw, dt)


def _bits(r, nbits):
    return np.unpackbits(np.frombuffer(r.take(nbits // 8), np.uint8), bitorder="little").astype(bool)


def _read_compressed(r, ctx, count, value_mask):
    """io::readCompressedValues: count values of a node, inactive ones rebuilt from the metadata."""
    dtype, ch, half, compression, bg = ctx
    meta = r.take(1)[0]
    inactive0 = -bg if meta == NO_MASK_AND_MINUS_BG else bg
    inactive1 = bg
    if meta in (NO_MASK_AND_ONE_INACTIVE_VAL, MASK_AND_ONE_INACTIVE_VAL, MASK_AND_TWO_INACTIVE_VALS):
        inactive0 = r.array(dtype, ch).reshape(bg.shape)
        if meta == MASK_AND_TWO_INACTIVE_VALS:
            inactive1 = r.array(dtype, ch).reshape(bg.shape)
    selection = None
    if meta in (MASK_AND_NO_INACTIVE_VALS, MASK_AND_ONE_INACTIVE_VAL, MASK_AND_TWO_INACTIVE_VALS):
        selection = _bits(r, count)
    n = count
    if compression & COMPRESS_ACTIVE_MASK and meta != NO_MASK_AND_ALL_VALS:
        n = int(value_mask.sum())
    if half and n == 0:                                # io::HalfReader reads nothing then
        vals = np.zeros(0, dtype)
    else:
        vals = _read_data(r, np.float16 if half else dtype, n * ch, compression).astype(dtype)
    vals = vals.reshape((n, ch) if ch > 1 else (n,))
    if n == count:
        return vals
    out = np.empty((count, ch) if ch > 1 else (count,), dtype)
    if selection is None:
        out[...] = inactive0
    else:
        out[...] = inactive0
        out[selection] = inactive1
    out[value_mask] = vals
    return out


def _origin_of(offset, log2, child_log2):
    dim = 1 << log2
    x, y, z = offset >> (2 * log2), (offset >> log2) & (dim - 1), offset & (dim - 1)
    return np.stack([x, y, z], axis=-1) << child_log2


def _read_internal(r, ctx, origin, level, grid, leaves):
    log2, child_log2 = LEVELS[level]
    n = 1 << (3 * log2)
    child_mask, value_mask = _bits(r, n), _bits(r, n)
    values = _read_compressed(r, ctx, n, value_mask)
    tiles = np.flatnonzero(~child_mask)
    # Only tiles that are active or differ from the background matter to a dense copy.
    differ = np.any((values[tiles] != ctx[4]).reshape(len(tiles), ctx[1]), axis=1) | value_mask[tiles]
    for off in tiles[differ]:
        grid.tiles.append((tuple(origin + _origin_of(off, log2, child_log2)), 1 << child_log2,
                           values[off].copy(), bool(value_mask[off])))
    for off in np.flatnonzero(child_mask):
        o = origin + _origin_of(off, log2, child_log2)
        if level + 1 == len(LEVELS) - 1:
            leaves.append((o, _bits(r, 512)))           # leaf topology: its value mask only
        else:
            _read_internal(r, ctx, o, level + 1, grid, leaves)


def _read_grid(r, name, gtype, half, compression_from_header, version):
    dtype, ch = VALUE_TYPES[gtype]
    compression = r.u32() if version >= MIN_FILE_VERSION else compression_from_header
    meta = _read_metamap(r)
    matrix = _read_transform(r)
    grid = Grid(name, gtype, 0.0, matrix, meta)
    if r.unpack("i")[0] != 1:
        raise VDBError(f"{r.path}: grid {name!r}: multi-buffer trees are not supported")
    bg = r.array(dtype, ch).reshape(grid.background.shape)
    grid.background = bg
    ctx = (dtype, ch, half, compression, bg)
    ntiles, nchildren = r.unpack("II")
    for _ in range(ntiles):
        o = r.unpack("3i")
        v = r.array(dtype, ch).reshape(bg.shape)
        act = r.take(1)[0] != 0
        grid.tiles.append((o, 1 << 12, v, act))
    leaves = []
    for _ in range(nchildren):
        o = np.array(r.unpack("3i"), np.int64)
        _read_internal(r, ctx, o, 0, grid, leaves)
    # Buffers, in the same order as the topology: each leaf's mask again, then its values.
    origins, values, masks = [], [], []
    for o, _ in leaves:
        mask = _bits(r, 512)
        vals = _read_compressed(r, ctx, 512, mask)
        origins.append(o)
        masks.append(mask.reshape(8, 8, 8))
        values.append(vals.reshape((8, 8, 8, ch) if ch > 1 else (8, 8, 8)))
    if leaves:
        grid.leaf_origins = np.array(origins, np.int64)
        grid.leaf_values = np.array(values, dtype)
        grid.leaf_masks = np.array(masks, bool)
    return grid


def value_type_of(grid_type):
    """'float' for 'Tree_float_5_4_3' etc.; None for a type this module cannot read."""
    if grid_type.endswith(HALF_SUFFIX):
        grid_type = grid_type[:-len(HALF_SUFFIX)]
    vt = grid_type[5:-6] if grid_type.startswith("Tree_") and grid_type.endswith("_5_4_3") else None
    return vt if vt in VALUE_TYPES else None


def read_header(path):
    """-> (file metadata, [(grid name, grid type, end offset)]): names and types only."""
    return _scan(path, None)[:2]


def read(path, names=None):
    """{name: Grid} for the named grids (all supported ones if names is None).
    Raises VDBError naming the file for a missing grid, an unsupported type or a damaged file."""
    return _scan(path, names)[2]


def _scan(path, names):
    with open(path, "rb") as f:
        data = f.read()
    r = _Reader(memoryview(data), str(path))
    if len(data) < 8 or r.unpack("q")[0] != MAGIC:
        raise VDBError(f"{path}: not an OpenVDB file")
    version = r.u32()
    if version < MIN_FILE_VERSION:
        raise VDBError(f"{path}: OpenVDB file format {version} is older than supported ({MIN_FILE_VERSION})")
    r.unpack("II")                                      # library version
    has_offsets = r.take(1)[0]
    if not has_offsets:
        raise VDBError(f"{path}: a VDB stream without grid offsets is not supported")
    r.take(36)                                          # uuid, as text
    file_meta = _read_metamap(r)
    listing, grids = [], {}
    wanted = None if names is None else set(names)
    for _ in range(r.unpack("i")[0]):
        unique = r.string()
        gtype = r.string()
        r.string()                                      # instance parent
        _, _, end = r.unpack("3q")
        name = unique.split("\x1e")[0]
        half = gtype.endswith(HALF_SUFFIX)
        base = gtype[:-len(HALF_SUFFIX)] if half else gtype
        vt = value_type_of(base)
        listing.append((name, base, end))
        take = (vt in VALUE_TYPES) if wanted is None else (name in wanted)
        if take and name not in grids:
            if vt not in VALUE_TYPES:
                raise VDBError(f"{path}: grid {name!r} of type {base} is not supported "
                               f"(only {', '.join(f'Tree_{t}_5_4_3' for t in VALUE_TYPES)})")
            grids[name] = _read_grid(r, name, vt, half, COMPRESS_ZIP | COMPRESS_ACTIVE_MASK, version)
        r.p = end
    if wanted is not None:
        missing = wanted - set(grids)
        if missing:
            raise VDBError(f"{path}: no grid named {', '.join(sorted(missing))}")
    return file_meta, listing, grids


# ---------------------------------------------------------------- writing


def _string(s):
    b = s.encode("utf-8")
    return struct.pack("<I", len(b)) + b


def _meta_bytes(meta):
    out = [struct.pack("<I", len(meta))]
    for name, (typ, value) in sorted(meta.items()):
        if typ == "string":
            raw = value.encode("utf-8")
        else:
            fmt = {"bool": "?", "int32": "i", "int64": "q", "float": "f", "vec3i": "3i", "vec3d": "3d"}[typ]
            raw = struct.pack("<" + fmt, *(value if isinstance(value, (tuple, list)) else (value,)))
        out += [_string(name), _string(typ), struct.pack("<I", len(raw)), raw]
    return b"".join(out)


def _transform_bytes(m):
    m = np.asarray(m, float)
    lin, t = m[:3, :3], m[:3, 3]
    d = np.diag(lin)
    if np.allclose(lin, np.diag(d), atol=0) and np.all(t == 0) and np.all(d == d[0]) and d[0] > 0:
        s = np.full(3, d[0])
        vecs = (s, s, 1 / s, 1 / (s * s), 0.5 / s)
        return _string("UniformScaleMap") + b"".join(struct.pack("<3d", *v) for v in vecs)
    if abs(np.linalg.det(lin)) < 3e-15:
        raise VDBError("matrix: the grid transform is singular")
    return _string("AffineMap") + struct.pack("<16d", *m.T.reshape(-1))


def _write_data(out, arr, compression):
    raw = np.ascontiguousarray(arr).astype(arr.dtype.newbyteorder("<"), copy=False).tobytes()
    if compression & COMPRESS_ZIP:
        z = zlib.compress(raw) if raw else b""
        if raw and len(z) < len(raw):
            out.write(struct.pack("<q", len(z)) + z)
        else:
            out.write(struct.pack("<q", -len(raw)) + raw)
    else:
        out.write(raw)


def _write_compressed(out, values, mask, compression):
    """Active-mask compression with every inactive value the background: only active ones go out."""
    if compression & COMPRESS_ACTIVE_MASK:
        out.write(bytes([NO_MASK_OR_INACTIVE_VALS]))
        _write_data(out, values[mask], compression)
    else:
        out.write(bytes([NO_MASK_AND_ALL_VALS]))
        _write_data(out, values, compression)


def _mask_bytes(bits):
    return np.packbits(np.asarray(bits, bool).reshape(-1), bitorder="little").tobytes()


def _tree_layout(origins):
    """{root child origin: {level-1 origin: [leaf indices]}}, all sorted as OpenVDB orders them."""
    tree = {}
    for i, o in enumerate(origins):
        o5 = tuple(int(x) for x in (o >> 12) << 12)
        o4 = tuple(int(x) for x in (o >> 7) << 7)
        tree.setdefault(o5, {}).setdefault(o4, []).append(i)
    return {k: {k4: sorted(v, key=lambda i: tuple(origins[i])) for k4, v in sorted(tree[k].items())}
            for k in sorted(tree)}


def _internal_topology(out, origin, child_origins, log2, child_log2, bg, compression):
    n = 1 << (3 * log2)
    rel = (np.asarray(child_origins, np.int64) - origin) >> child_log2
    offs = (rel[:, 0] << (2 * log2)) | (rel[:, 1] << log2) | rel[:, 2]
    child = np.zeros(n, bool)
    child[offs] = True
    out.write(_mask_bytes(child) + _mask_bytes(np.zeros(n, bool)))
    values = np.empty((n,) + bg.shape, bg.dtype)
    values[...] = bg
    _write_compressed(out, values, np.zeros(n, bool), compression)


def _grid_bytes(g, compression):
    dtype, ch = VALUE_TYPES[g.value_type]
    bg = np.asarray(g.background, dtype)
    out = io.BytesIO()
    bbox = g.active_bbox()
    lo, hi = bbox if bbox is not None else (np.zeros(3, int), np.zeros(3, int))
    meta = {k: v for k, v in g.metadata.items() if isinstance(v, tuple) and len(v) == 2
            and isinstance(v[0], str) and not k.startswith("file_")}
    meta.update({
        "class": ("string", str(g.metadata.get("class", "unknown")) if not isinstance(
            g.metadata.get("class"), tuple) else g.metadata["class"][1]),
        "name": ("string", g.name),
        "is_saved_as_half_float": ("bool", False),
        "file_bbox_min": ("vec3i", tuple(int(x) for x in lo)),
        "file_bbox_max": ("vec3i", tuple(int(x) for x in hi)),
        "file_compression": ("string", "zip + active values" if compression & COMPRESS_ZIP else "active values"),
        "file_mem_bytes": ("int64", int(g.leaf_values.nbytes + g.leaf_masks.size // 8)),
        "file_voxel_count": ("int64", g.active_voxel_count()),
    })
    if ch == 3:
        meta.setdefault("vector_type", ("string", "invariant"))
    out.write(struct.pack("<I", compression))
    out.write(_meta_bytes(meta))
    out.write(_transform_bytes(g.matrix))
    topo_start = out.tell()
    out.write(struct.pack("<i", 1) + bg.tobytes())
    origins = np.asarray(g.leaf_origins, np.int64)
    layout = _tree_layout(origins)
    if g.tiles:
        raise VDBError(f"grid {g.name!r}: writing tiles is not supported; use leaves (from_dense)")
    out.write(struct.pack("<II", 0, len(layout)))
    order = []
    for o5, sub in layout.items():
        out.write(struct.pack("<3i", *o5))
        _internal_topology(out, np.array(o5), list(sub), 5, 7, bg, compression)
        for o4, leaf_ids in sub.items():
            _internal_topology(out, np.array(o4), origins[leaf_ids], 4, 3, bg, compression)
            for i in leaf_ids:
                out.write(_mask_bytes(g.leaf_masks[i]))
                order.append(i)
    block_start = out.tell()
    for i in order:
        m = np.asarray(g.leaf_masks[i], bool).reshape(-1)
        out.write(_mask_bytes(m))
        _write_compressed(out, np.asarray(g.leaf_values[i], dtype).reshape((512, ch) if ch > 1 else (512,)),
                          m, compression)
    return out.getvalue(), topo_start, block_start


def write(path, grids, compression="zip"):
    """Write Grids to path. compression: 'zip' (zlib, as OpenVDB without blosc) or 'none'."""
    if compression not in ("zip", "none"):
        raise VDBError(f"compression: {compression!r} is not 'zip' or 'none'")
    flags = COMPRESS_ACTIVE_MASK | (COMPRESS_ZIP if compression == "zip" else 0)
    names = [g.name for g in grids]
    if len(set(names)) != len(names):
        raise VDBError(f"grids: duplicate grid names in {names}")
    head = struct.pack("<qIII", MAGIC, FILE_VERSION, 11, 0) + b"\x01"
    head += str(uuid.uuid4()).upper().encode("ascii") + struct.pack("<I", 0)   # no file metadata
    head += struct.pack("<i", len(grids))
    parts = [head]
    pos = len(head)
    for g in grids:
        desc = _string(g.name) + _string(f"Tree_{g.value_type}_5_4_3") + _string("")
        body, _, block = _grid_bytes(g, flags)
        grid_pos = pos + len(desc) + 24
        parts += [desc, struct.pack("<3q", grid_pos, grid_pos + block, grid_pos + len(body)), body]
        pos = grid_pos + len(body)
    with open(path, "wb") as f:
        f.write(b"".join(parts))
    return str(path)
