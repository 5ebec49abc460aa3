"""Helpers shared by test folders that run on plain CPython (imported as tests.helpers)."""
import numpy as np


def cycles(edges):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def sparse_grid(shape, seed, vec=False, dtype=np.float32):
    """A random grid with 30% of its voxels active (-> values, active mask)."""
    rng = np.random.default_rng(seed)
    full = shape + ((3,) if vec else ())
    a = (rng.random(full) + 0.1).astype(dtype)
    keep = rng.random(shape) > 0.7
    a[~keep] = 0
    return a, keep


def active_box(keep, ijk):
    """The index box (lo, hi) of a mask's active voxels, offset by ijk."""
    idx = np.argwhere(keep)
    return tuple(idx.min(axis=0) + ijk), tuple(idx.max(axis=0) + ijk)
