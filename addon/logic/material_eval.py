"""Volume material (as a plain graph description) -> extinction and emission per voxel.

The Blender layer turns a node tree into a plain description (see `describe` in
blender/material_read.py):

    {"output": NODE_NAME,
     "nodes": {NAME: {"type": bl_idname, "props": {...},
                      "inputs": {IDENTIFIER: {"value": v} | {"link": [NODE_NAME, OUTPUT_IDENTIFIER]}}}}}

and this module evaluates it over numpy grids following Cycles' definitions (checked against its
OSL shaders), so the ray-volume matches what Cycles renders. `evaluate` treats scattering as
absorption (no in-scattered light); `evaluate_media` also returns the scattering coefficient and
the Henyey-Greenstein anisotropy, which logic/lighting.py turns into in-scattered light.
Unsupported nodes give a warning naming them and evaluate to their inputs' defaults / zero.
"""
import numpy as np

from . import blackbody

LUMINANCE = blackbody.LUMINANCE
SCATTER_NOTE = "scattering is approximated as absorption (no in-scattered light)"

# Principled Volume defaults that matter when an input is missing from the description.
_ATTRIBUTE_SOCKETS = {"ShaderNodeVolumePrincipled": ("Density Attribute", "Color Attribute",
                                                     "Temperature Attribute")}
_VOLUME_INFO = {"Color": "color", "Density": "density", "Flame": "flame", "Temperature": "temperature"}


def reachable(desc):
    """Names of the nodes feeding the output's Volume socket."""
    seen, stack = set(), [desc["output"]]
    while stack:
        name = stack.pop()
        if name in seen or name not in desc["nodes"]:
            continue
        seen.add(name)
        node = desc["nodes"][name]
        for ident, inp in node["inputs"].items():
            if name == desc["output"] and ident != "Volume":
                continue
            if "link" in inp:
                stack.append(inp["link"][0])
    return seen


def required_grids(desc):
    """Grid names the material reads (so only those are loaded from disk)."""
    names = set()
    for name in reachable(desc):
        node = desc["nodes"][name]
        t = node["type"]
        if t == "ShaderNodeAttribute":
            names.add(node["props"].get("attribute_name", ""))
        elif t == "ShaderNodeVolumeInfo":
            names.update(_VOLUME_INFO.values())
        elif t == "ShaderNodeVolumePrincipled":
            for ident in _ATTRIBUTE_SOCKETS[t]:
                if ident == "Temperature Attribute" and not _blackbody_used(node):
                    continue    # read only where blackbody emission depends on it
                inp = node["inputs"].get(ident, {})
                if "link" not in inp and inp.get("value"):
                    names.add(inp["value"])
    names.discard("")
    return names


def _blackbody_used(node):
    """Whether a Principled Volume's output depends on its temperature (blackbody intensity linked
    or above the 1e-3 that _principled evaluates from)."""
    inp = node["inputs"].get("Blackbody Intensity", {"value": 0.0})
    return "link" in inp or float(inp.get("value") or 0.0) > 1e-3


def _to_float(kind, v):
    if kind == "color":
        return v @ LUMINANCE
    if kind == "vector":
        return v.mean(axis=-1)
    return v


def _to_color(kind, v):
    if kind == "float":
        # Grey: the three channels as one broadcast view (not copied; `lazy` keeps it unexpanded).
        v = np.asarray(v) if isinstance(v, np.ndarray) and v.dtype == np.float32 else np.asarray(v, np.float64)
        return np.broadcast_to(v[..., None], v.shape + (3,))
    return v


def _is_zero(x):
    """An all-zero broadcast (the empty shader part `shader()` makes): adding it changes nothing."""
    return isinstance(x, np.ndarray) and not any(x.strides) and x.size > 0 and x.flat[0] == 0


def _clamped(x, shape):
    """max(x, 0) as a new C-contiguous float32 array of `shape` (x broadcasts to it). A value
    constant over the grid (all strides 0) is filled, not computed per voxel."""
    x = np.broadcast_to(x, shape)
    if not any(x.strides):
        v = np.maximum(np.float32(x.flat[0]), np.float32(0.0))
        return np.zeros(shape, np.float32) if v == 0 else np.full(shape, v, np.float32)
    out = np.empty(shape, np.float32)
    np.maximum(x, np.float32(0.0), out=out)
    return out


def _clamped_rgb(x, full):
    """max(x, 0) as a new C-contiguous float32 (..., 3) array, channel by channel: numpy's
    loops over a length-3 last axis (broadcasts into it) run several times slower."""
    x = np.broadcast_to(x, full)
    if x.flags.c_contiguous or not any(x.strides):
        return _clamped(x, full)
    if x.strides[-1] == 0:      # grey: once per voxel, copied into the three channels
        g = x[..., 0]
        out = np.empty(full, np.float32)
        np.maximum(g, np.float32(0.0), out=out[..., 0])
        out[..., 1] = out[..., 0]
        out[..., 2] = out[..., 0]
        return out
    out = np.empty(full, np.float32)
    for ch in range(3):
        np.maximum(x[..., ch], np.float32(0.0), out=out[..., ch])
    return out


_MATH = {
    "ADD": lambda a, b, c: a + b, "SUBTRACT": lambda a, b, c: a - b,
    "MULTIPLY": lambda a, b, c: a * b,
    "DIVIDE": lambda a, b, c: np.divide(a, b, out=np.zeros(np.broadcast(a, b).shape), where=b != 0),
    "MULTIPLY_ADD": lambda a, b, c: a * b + c,
    "POWER": lambda a, b, c: np.where(a >= 0, np.power(np.abs(a), b), 0.0),
    "MINIMUM": lambda a, b, c: np.minimum(a, b), "MAXIMUM": lambda a, b, c: np.maximum(a, b),
    "ABSOLUTE": lambda a, b, c: np.abs(a), "SQRT": lambda a, b, c: np.sqrt(np.maximum(a, 0)),
    "EXPONENT": lambda a, b, c: np.exp(a),
    "LESS_THAN": lambda a, b, c: (a < b).astype(np.float64),
    "GREATER_THAN": lambda a, b, c: (a > b).astype(np.float64),
    "SIGN": lambda a, b, c: np.sign(a), "FLOOR": lambda a, b, c: np.floor(a),
    "CEIL": lambda a, b, c: np.ceil(a),
}


class _Evaluator:
    def __init__(self, desc, grids, shape):
        self.desc, self.grids, self.shape = desc, grids, shape
        self.memo = {}
        self.warnings = []
        self.phases = []            # (anisotropy, weight) of each scattering closure
        self.owned = []             # (..., 3) arrays made here, seen by nobody outside
        self.scatter_seen = False
        self.unsupported = []       # names of the nodes reached that evaluate to nothing here

    def warn(self, text):
        if text not in self.warnings:
            self.warnings.append(text)

    def grid(self, name, who):
        g = self.grids.get(name)
        if g is None:
            self.warn(f"node '{who}': grid '{name}' not found in the volume, read as 0")
        return g

    # -- inputs ---------------------------------------------------------------------------
    def input(self, node_name, ident, want):
        node = self.desc["nodes"][node_name]
        inp = node["inputs"].get(ident)
        if inp is None:
            return None
        if "link" in inp:
            kind, v = self.output(*inp["link"])
        else:
            v = inp["value"]
            if isinstance(v, str):
                return v
            v = np.asarray(v, dtype=np.float64)
            kind = "float" if v.ndim == 0 else ("color" if v.shape[-1] in (3, 4) else "vector")
            if kind == "color":
                v = v[:3]
        if want == "shader":
            return v if kind == "shader" else None
        if kind == "shader":
            self.warn(f"node '{node_name}': a shader is linked to a value socket, read as 0")
            return 0.0 if want == "float" else np.zeros(3)
        return _to_float(kind, v) if want == "float" else _to_color(kind, v)

    def value(self, node_name, ident, want, default):
        v = self.input(node_name, ident, want)
        return default if v is None else v

    # -- outputs ---------------------------------------------------------------------------
    def output(self, node_name, out_ident):
        key = (node_name, out_ident)
        if key not in self.memo:
            self.memo[key] = self._eval(node_name, out_ident)
        return self.memo[key]

    def shader(self, ext=0.0, emi=0.0, sca=0.0):
        """('shader', (extinction RGB, emission RGB, scattering RGB)), broadcast to shape + (3,)."""
        full = self.shape + (3,)

        def as3(x):
            # float32 like the grids: per-voxel work here is part of the per-frame budget.
            x = np.asarray(x, dtype=np.float32)
            if x.ndim == len(self.shape):      # a scalar field is grey
                x = x[..., None]
            return x if x.shape == full else np.broadcast_to(x, full)
        return "shader", (as3(ext), as3(emi), as3(sca))

    def tinted(self, colour, field):
        """colour (3,) times a scalar field; stays a scalar (grey) field when the colour is grey,
        so grey media never expand to three channels."""
        c = np.asarray(colour, dtype=np.float32).reshape(-1)[:3]
        f = np.asarray(field, dtype=np.float32)
        if c[0] == c[1] == c[2]:
            return f if c[0] == 1 else f * c[0]
        if f.ndim == 0:
            return f * c
        out = np.empty(f.shape + (3,), np.float32)     # channel by channel (see _clamped_rgb)
        for ch in range(3):
            np.multiply(f, c[ch], out=out[..., ch])
        self.owned.append(out)
        return out

    def lazy(self, fn, x, y):
        """fn(x, y) on (..., 3) arrays, keeping channel-broadcast (grey) arrays unexpanded."""
        if x.strides[-1] == 0 and y.strides[-1] == 0:
            r = fn(x[..., :1], y[..., :1])
            return np.broadcast_to(r, np.broadcast_shapes(r.shape[:-1] + (3,), self.shape + (3,)))
        return fn(x, y)

    def _eval(self, name, out):
        node = self.desc["nodes"][name]
        t = node["type"]
        p = node["props"]
        V = self.value
        if t == "NodeReroute":
            link = node["inputs"].get("Input", {}).get("link")
            return self.output(*link) if link else ("float", 0.0)
        if t == "ShaderNodeValue":
            return "float", float(p.get("value", 0.0))
        if t == "ShaderNodeRGB":
            return "color", np.asarray(p.get("color", (0, 0, 0)), np.float64)[:3]
        if t == "ShaderNodeAttribute":
            g = self.grid(p.get("attribute_name", ""), name)
            if g is None:
                g = np.zeros(self.shape, np.float32)
            if out == "Fac":
                return "float", g if g.ndim == 3 else g @ LUMINANCE
            if out in ("Color", "Vector"):
                return ("color" if out == "Color" else "vector"), (_to_color("float", g) if g.ndim == 3 else g)
            return "float", np.ones(self.shape)  # Alpha
        if t == "ShaderNodeVolumeInfo":
            g = self.grids.get(_VOLUME_INFO.get(out, ""))
            if g is None:
                return ("color" if out == "Color" else "float"), 0.0
            return ("color", _to_color("float", g) if g.ndim == 3 else g) if out == "Color" else \
                ("float", g if g.ndim == 3 else g @ LUMINANCE)
        if t == "ShaderNodeMath":
            op = p.get("operation", "ADD")
            a = V(name, "Value", "float", 0.5)
            b = V(name, "Value_001", "float", 0.5)
            c = V(name, "Value_002", "float", 0.5)
            fn = _MATH.get(op)
            if fn is None:
                self.warn(f"node '{name}': Math operation {op} not supported, read as its first input")
                r = a
            elif op == "MULTIPLY" and np.ndim(b) == 0 and b == 1 \
                    or op in ("ADD", "SUBTRACT") and np.ndim(b) == 0 and b == 0:
                r = np.asarray(a, np.float32)      # x * 1, x + 0, x - 0: no pass over the grid
            elif op in ("MULTIPLY", "ADD") and np.ndim(a) == 0 and a == (1 if op == "MULTIPLY" else 0):
                r = np.asarray(b, np.float32)
            else:
                r = fn(*(np.asarray(x, np.float32) for x in (a, b, c)))
            if p.get("use_clamp"):
                r = np.clip(r, 0.0, 1.0)
            return "float", r
        if t == "ShaderNodeBlackbody":
            return "color", np.maximum(blackbody.normalised_rgb(V(name, "Temperature", "float", 1500.0)), 0.0)
        if t == "ShaderNodeVolumeAbsorption":
            col = V(name, "Color", "color", np.full(3, 0.8))
            dens = V(name, "Density", "float", 1.0)
            if np.ndim(col) == 1:
                # (1 - col)^+ >= 0, so the final clamp of the extinction clamps the density too:
                # max(c d, 0) = c max(d, 0); no pass of its own over the grid.
                return self.shader(self.tinted(np.maximum(1.0 - col, 0.0), dens))
            dens = np.maximum(dens, 0.0)
            return self.shader(np.maximum(1.0 - np.asarray(col), 0.0) * np.asarray(dens)[..., None])
        if t == "ShaderNodeVolumeScatter":
            self.scatter_seen = True
            col = V(name, "Color", "color", np.full(3, 0.8))
            dens = np.maximum(V(name, "Density", "float", 1.0), 0.0)
            if np.ndim(col) == 1:
                s = self.tinted(np.maximum(col, 0.0), dens)
            else:
                s = np.maximum(np.asarray(col), 0.0) * np.asarray(dens)[..., None]
            self.phase(name, s)
            return self.shader(s, 0.0, s)
        if t == "ShaderNodeEmission":
            col = V(name, "Color", "color", np.ones(3))
            s = V(name, "Strength", "float", 1.0)
            if np.ndim(col) == 1:       # one colour: scaled per channel, grey stays one channel
                return self.shader(0.0, self.tinted(col, s))
            return self.shader(0.0, np.asarray(col) * np.asarray(s)[..., None])
        if t == "ShaderNodeVolumePrincipled":
            return self._principled(name)
        if t == "ShaderNodeAddShader":
            a = self.input(name, "Shader", "shader")
            b = self.input(name, "Shader_001", "shader")
            z = self.shader()[1]
            a, b = a or z, b or z
            return "shader", tuple(x if _is_zero(y) else y if _is_zero(x) else self.lazy(np.add, x, y)
                                   for x, y in zip(a, b))
        if t == "ShaderNodeMixShader":
            f = np.clip(V(name, "Fac", "float", 0.5), 0.0, 1.0)
            f = np.asarray(f)[..., None]
            a = self.input(name, "Shader", "shader")
            b = self.input(name, "Shader_001", "shader")
            z = self.shader()[1]
            a, b = a or z, b or z
            f = np.float32(f) if np.ndim(f) == 1 else f.astype(np.float32)
            mix = lambda x, y: x * (1 - f) + y * f  # noqa: E731
            return "shader", tuple(self.lazy(mix, x, y) for x, y in zip(a, b))
        self.warn(f"node '{name}' ({t}) is not supported by the ray-volume; it is read as 0")
        if name not in self.unsupported:
            self.unsupported.append(name)
        return ("shader", self.shader()[1]) if out in ("Volume", "BSDF", "Emission", "Shader") \
            else ("float", 0.0)

    def _principled(self, name):
        V = self.value
        dens = np.maximum(V(name, "Density", "float", 1.0), 0.0)
        dattr = V(name, "Density Attribute", "str", "density")
        if dattr:
            g = self.grids.get(dattr)
            if g is None:
                self.warn(f"node '{name}': density grid '{dattr}' not found, density left uniform")
            else:
                dens = np.maximum(dens * (g if g.ndim == 3 else g @ LUMINANCE), 0.0)
        scatter = np.asarray(V(name, "Color", "color", np.full(3, 0.5)), np.float64)
        cattr = V(name, "Color Attribute", "str", "")
        if cattr and cattr in self.grids:
            g = self.grids[cattr]
            scatter = scatter * (_to_color("float", g) if g.ndim == 3 else g)
        absorb_col = np.sqrt(np.maximum(V(name, "Absorption Color", "color", np.zeros(3)), 0.0))
        absorb = np.maximum(1.0 - scatter, 0.0) * np.maximum(1.0 - absorb_col, 0.0)
        if np.any(np.asarray(scatter) * np.max(dens) > 1e-5):
            self.scatter_seen = True
        if np.ndim(scatter) == 1:
            ext = self.tinted(scatter + absorb, dens)
            sca = self.tinted(np.maximum(scatter, 0.0), dens)
        else:
            ext = (scatter + absorb) * np.asarray(dens)[..., None]
            sca = np.maximum(scatter, 0.0) * np.asarray(dens)[..., None]
        self.phase(name, sca)
        es = np.maximum(V(name, "Emission Strength", "float", 0.0), 0.0)
        ecol = V(name, "Emission Color", "color", np.ones(3))
        if np.ndim(ecol) == 1:
            emi = self.tinted(ecol, es)
            if np.ndim(emi) == len(self.shape):     # grey field: one channel, broadcast to three
                emi = emi[..., None]
        else:
            emi = np.asarray(es)[..., None] * np.asarray(ecol)
        bi = np.asarray(V(name, "Blackbody Intensity", "float", 0.0), np.float64)
        if np.any(bi > 1e-3):
            temp = np.asarray(V(name, "Temperature", "float", 1000.0), np.float64)
            tattr = V(name, "Temperature Attribute", "str", "temperature")
            if tattr:
                g = self.grids.get(tattr)
                if g is None:
                    self.warn(f"node '{name}': temperature grid '{tattr}' not found")
                else:
                    temp = temp * np.maximum(g if g.ndim == 3 else g @ LUMINANCE, 0.0)
            temp = np.maximum(temp, 0.0)
            # Cycles: intensity = sigma * mix(1, T^4, blackbody_intensity), colour luminance 1.
            intensity = 1.80493573e-14 * (1.0 + bi * (temp ** 4 - 1.0))
            intensity = np.where(bi > 1e-3, intensity, 0.0)
            tint = np.asarray(V(name, "Blackbody Tint", "color", np.ones(3)))
            bb = blackbody.normalised_rgb(temp) * tint * np.asarray(intensity)[..., None]
            emi = emi + np.where(np.asarray(intensity)[..., None] > 1e-5, bb, 0.0)
        return self.shader(ext, emi, sca)

    def phase(self, name, sca):
        """Record a scattering closure's anisotropy, weighted by its largest coefficient."""
        g = self.value(name, "Anisotropy", "float", 0.0)
        if np.ndim(g) != 0:
            self.warn(f"node '{name}': a varying anisotropy is read as its mean")
            g = float(np.mean(g))
        ph = self.desc["nodes"][name]["props"].get("phase", "HENYEY_GREENSTEIN")
        if ph not in (None, "HENYEY_GREENSTEIN"):
            self.warn(f"node '{name}': phase function {ph} is approximated by Henyey-Greenstein")
        self.phases.append((float(g), float(np.max(sca)) if np.size(sca) else 0.0))


def evaluate(desc, grids, shape, rgb=False):
    """-> (extinction, emission, coloured, warnings): scattering counted as absorption only
    (see evaluate_media for the shapes)."""
    m = evaluate_media(desc, grids, shape, rgb=rgb)
    warn = m["warnings"]
    if m["scatter_seen"]:
        warn = warn + [SCATTER_NOTE]
    return m["extinction"], m["emission"], m["coloured"], warn


def evaluate_media(desc, grids, shape, rgb=False, density_scale=1.0):
    """-> dict: extinction float32 (shape) or (shape+(3,)), emission float32 (shape+(3,)),
    scattering, scattering_max (or None), anisotropy, coloured, scatter_seen, warnings.

    `coloured` says whether the RGB extinction differs between channels. Then, with rgb=True,
    extinction is returned per channel (the core gives RGB transmittance for it); with rgb=False
    it is the luminance-weighted grey, with a warning. Grey media always come back (shape).
    density_scale multiplies every coefficient, as Blender does for a scaled object
    (camera_math.density_scale)."""
    ev = _Evaluator(desc, grids, tuple(shape))
    v = ev.input(desc["output"], "Volume", "shader")
    if v is None:       # nothing linked: an empty medium (filled below, not computed)
        ext_rgb = emi = sca = np.zeros((), np.float32)
    else:
        ext_rgb, emi, sca = v
    shape = tuple(shape)
    full = shape + (3,)
    # Clamped at 0 into new float32 arrays (never the grids themselves; in place where the
    # evaluator made the array); grey parts (a channel stride of 0, by construction) are computed
    # once per voxel, constant ones only filled.
    if any(emi is a for a in ev.owned) and emi is not ext_rgb and emi is not sca:
        np.maximum(emi, np.float32(0.0), out=emi)       # made by the evaluator, for this output only
    else:
        emi = _clamped_rgb(np.asarray(emi, dtype=np.float32), full)
    ext_rgb = np.broadcast_to(np.asarray(ext_rgb, dtype=np.float32), full)
    if ext_rgb.strides[-1] == 0:      # grey by construction: no per-channel check needed
        ext = _clamped(ext_rgb[..., 0], shape)
        coloured = False
    else:
        ext_rgb = _clamped_rgb(ext_rgb, full)
        r, g, b = ext_rgb[..., 0], ext_rgb[..., 1], ext_rgb[..., 2]
        coloured = not (np.array_equal(r, g) and np.array_equal(g, b))
        ext = (ext_rgb if rgb else ext_rgb @ LUMINANCE.astype(np.float32)) if coloured else np.ascontiguousarray(r)
    if coloured and not rgb:
        ev.warn("coloured absorption is approximated by its grey (luminance) value")
    sca = np.broadcast_to(np.asarray(sca, dtype=np.float32), full)
    if sca.strides[-1] == 0:
        sca = sca[..., 0]
        # constant (no scattering, most often): its maximum is known without a pass over it
        sca_max = float(np.maximum(sca.flat[0], 0)) if not any(sca.strides) else None
        sca = _clamped(sca, shape)      # grey: one channel
    else:
        sca_max = None
        sca = _clamped_rgb(sca, full)
        if np.array_equal(sca[..., 0], sca[..., 1]) and np.array_equal(sca[..., 1], sca[..., 2]):
            sca = np.ascontiguousarray(sca[..., 0])
    # Several scattering closures: one HG lobe with their weighted mean anisotropy.
    wsum = sum(w for _, w in ev.phases)
    g = sum(g * w for g, w in ev.phases) / wsum if wsum > 0 else 0.0
    if len({round(g, 6) for g, w in ev.phases if w > 0}) > 1:
        ev.warn("several anisotropies are approximated by their weighted mean")
    k = np.float32(density_scale)
    if k != 1:      # a rotation alone gives 1 to within float32: no pass then
        ext, emi, sca = ext * k, emi * k, sca * k
        sca_max = None if sca_max is None else sca_max * float(k)
    return {"extinction": np.ascontiguousarray(ext, dtype=np.float32),
            "emission": np.ascontiguousarray(emi, dtype=np.float32),
            "scattering": sca, "anisotropy": float(g), "coloured": coloured,
            "scattering_max": sca_max,      # None: not known without a pass (lights_update makes it)
            "scatter_seen": ev.scatter_seen, "warnings": ev.warnings,
            # Reached nodes that were read as 0 (textures, node groups...): the volume is then
            # left to Eevee's own volumetrics (blender/build/volume_update.py).
            "unsupported": list(ev.unsupported)}
