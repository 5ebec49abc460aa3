"""Which volumes really overlap: oriented boxes in world space, grouped by the separating-axis test.

A volume's box is its grid's cell box, array index -0.5 .. n-0.5 on each axis, mapped to world by
its 4x4 array -> world matrix (a parallelepiped: rotation, scale and even shear are exact). Two
boxes overlap when no separating axis exists among the 3 + 3 face normals and the 9 edge cross
products. Boxes that only touch (overlap below `tolerance`, a fraction of the smaller voxel) are
separate: their hulls composite one over the other correctly without a joint grid.
"""
import numpy as np


def box(shape, array_to_world):
    """-> (centre (3,), half-edge vectors (3, 3) as rows) of a grid's cell box in world space."""
    shape = np.asarray(shape, dtype=np.float64)
    if shape.shape != (3,) or np.any(shape < 1):
        raise ValueError(f"shape must be 3 positive sizes, got {shape.tolist()}")
    m = np.asarray(array_to_world, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"array_to_world must be 4x4, got {m.shape}")
    centre = m[:3, :3] @ ((shape - 1.0) / 2.0) + m[:3, 3]
    half = (m[:3, :3] * (shape / 2.0)).T       # row i: half the edge along array axis i
    return centre, half


def _axes(ha, hb):
    ea, eb = ha, hb
    cand = [np.cross(ea[1], ea[2]), np.cross(ea[2], ea[0]), np.cross(ea[0], ea[1]),
            np.cross(eb[1], eb[2]), np.cross(eb[2], eb[0]), np.cross(eb[0], eb[1])]
    cand += [np.cross(a, b) for a in ea for b in eb]
    out = []
    for c in cand:
        n = np.linalg.norm(c)
        if n > 1e-12 * max(np.abs(ea).max(), np.abs(eb).max()) ** 2:
            out.append(c / n)
    return out


def penetration(box_a, box_b):
    """Smallest overlap depth (world length) over all candidate axes; <= 0: separated/touching."""
    (ca, ha), (cb, hb) = box_a, box_b
    d = cb - ca
    depth = np.inf
    for ax in _axes(ha, hb):
        ra = np.abs(ha @ ax).sum()
        rb = np.abs(hb @ ax).sum()
        depth = min(depth, ra + rb - abs(d @ ax))
    return float(depth)


def voxel_length(array_to_world):
    """The shortest voxel edge of a grid (world length)."""
    return float(np.linalg.norm(np.asarray(array_to_world, dtype=np.float64)[:3, :3], axis=0).min())


def groups(volumes, tolerance=0.01):
    """volumes: list of (shape, array_to_world). -> list of index lists, each an overlap group
    (connected components: A-B and B-C overlapping put A, B, C in one group), in input order."""
    boxes = [box(s, m) for s, m in volumes]
    voxels = [voxel_length(m) for _, m in volumes]
    parent = list(range(len(volumes)))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(volumes)):
        for j in range(i + 1, len(volumes)):
            if penetration(boxes[i], boxes[j]) > tolerance * min(voxels[i], voxels[j]):
                parent[root(j)] = root(i)
    out = {}
    for i in range(len(volumes)):
        out.setdefault(root(i), []).append(i)
    return sorted(out.values(), key=lambda g: g[0])
