"""The cases of tests/platform/driver.c, run through the Python module: the same volumes (made
with +, -, *, / in double, rounded once to float, so numpy and C make the same bits), the same
views, methods and order.  tools/platform_test.py compares the driver's output with these."""
import numpy as np

SHAPE = (24, 22, 20)
VIEWS = [("inside", dict(eye=(10.3, 11.1, 9.7))), ("outside", dict(eye=(-9.5, 30.2, 14.1))),
         ("ortho", dict(direction=(0.3, -0.8, 0.5)))]
METHODS = [("linear", 1), ("linear", 3), ("cubic", 1), ("cubic", 3)]   # driver: interp outer, sub inner


def volume(kind):
    x, y, z = (a.astype(np.float64) for a in np.indices(SHAPE))
    if kind == "smooth":
        q1 = 1.0 - ((x - 10.5) ** 2 + (y - 11.0) ** 2 + (z - 9.0) ** 2) / 49.0
        q2 = 1.0 - ((x - 15.5) ** 2 + (y - 8.5) ** 2 + (z - 12.0) ** 2) / 16.0
        q1 = np.where(q1 > 0.0, q1 * q1, 0.0)
        q2 = np.where(q2 > 0.0, q2 * q2, 0.0)
        ext = 0.25 * q1 + 0.4 * q2
        emi = np.stack([0.5 * q1 + 0.1, 0.3 * q2, 0.2 * q1 * q2 + 0.05], -1)
    else:
        nx, ny, nz = SHAPE
        box = (x >= nx // 4) & (x < 3 * nx // 4) & (y >= ny // 4) & (y < 3 * ny // 4) & (z >= nz // 4) & (z < 3 * nz // 4)
        slab = (x >= nx // 2 - 1) & (x < nx // 2 + 2) & (y >= 2) & (y < ny - 2) & (z >= 3) & (z < nz - 3)
        ext = np.where(box, 0.3, 0.0)
        emi = np.stack([np.where(slab, v, 0.0) for v in (1.0, 0.6, 0.2)], -1)
    return ext.astype(np.float32), np.ascontiguousarray(emi.astype(np.float32))


def cases():
    """(name, extinction, emission, build keyword arguments) in the driver's order."""
    for kind in ("smooth", "sharp"):
        ext, emi = volume(kind)
        for vname, view in VIEWS:
            for interp, sub in METHODS:
                yield f"{kind} {vname} {interp}{sub}", ext, emi, dict(view, interpolation=interp, subgrid=sub)


def read_driver_output(path):
    n = int(np.prod(SHAPE))
    data = np.fromfile(path, dtype="<f4")
    per = 4 * n
    names = [c[0] for c in cases()]
    if data.size != per * len(names):
        raise ValueError(f"{path}: {data.size} floats, expected {per * len(names)}")
    return {name: (data[k * per: k * per + 3 * n].reshape(SHAPE + (3,)), data[k * per + 3 * n: (k + 1) * per].reshape(SHAPE))
            for k, name in enumerate(names)}
