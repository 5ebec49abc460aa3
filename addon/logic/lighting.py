"""Single scattering from lights, folded into the emission before the eye build (pure numpy).

    psi(v) = emission(v) + sigma_s(v) * sum_l E_l(v) * T_l(v) * p_HG(cos theta_l(v), g)

E_l is the light's irradiance at v on a surface facing it, T_l the transmittance from the light to
v (one more core build: a plane wavefront along a sun's direction, an octahedral one from a point
or spot light's position), theta_l the angle between the light's propagation direction and the
direction from v to the eye. Units are Cycles': a sun's strength is irradiance (W/m^2); a point
or spot light of power P (W) has intensity P / (4 pi) per steradian, so E = P / (4 pi d^2); a
spot's cone is smoothstep((cos a - cos(size/2)) / ((1 - cos(size/2)) * blend)). Colour, strength
and exposure multiply: strength = colour * energy * 2^exposure.

The world's light (a uniform colour) enters as an isotropic "sun from straight above" of
irradiance 4 pi L_w: sigma_s * L_w * T_top, T_top the transmittance from the top of the volume,
a cheap one-direction stand-in for the sky's occlusion by the medium (exact for a sky seen only
from above, brighter than Cycles at the sides of a volume, darker below it).
"""
import math
from dataclasses import dataclass

import numpy as np

G_LIMIT = 1.0 - 1e-3     # Cycles clamps |g| to 1 - 1e-3 in volume_henyey_greenstein_setup
INV_4PI = 1.0 / (4.0 * math.pi)
# A point light inside a voxel: 1 / d^2 is replaced by 1 / (d^2 + EPS2 h^2), whose value at
# d = 0 is the mean of 1 / r^2 over a ball of the voxel's volume (3 / R^2, R = h (3 / 4pi)^1/3).
EPS2 = (3.0 / (4.0 * math.pi)) ** (2.0 / 3.0) / 3.0
NEGLIGIBLE = 1e-4        # radiance a light may add at most (display units) before it is skipped


@dataclass(frozen=True)
class Light:
    name: str
    kind: str                   # "SUN", "POINT", "SPOT"
    power: tuple                # SUN: irradiance RGB (W/m^2); POINT/SPOT: intensity RGB (W/sr)
    position: tuple = (0.0, 0.0, 0.0)
    direction: tuple = (0.0, 0.0, -1.0)   # SUN: propagation; SPOT: cone axis (world, unit)
    cos_half: float = -1.0      # SPOT: cos(spot_size / 2)
    blend: float = 0.0          # SPOT: spot_blend
    isotropic: bool = False     # the world's light: phase 1 / (4 pi) whatever g
    radius: float = 0.0         # POINT/SPOT: Blender's light radius (shadow_soft_size)
    soft: bool = True           # POINT/SPOT: use_soft_falloff


def _unit(v, what):
    v = np.asarray(v, dtype=np.float64)
    n = float(np.linalg.norm(v))
    if not math.isfinite(n) or n == 0.0:
        raise ValueError(f"{what} must be a finite non-zero vector, not {v.tolist()}")
    return v / n


def from_blender(name, kind, color, energy, matrix_world, exposure=0.0, spot_size=math.pi, spot_blend=0.0,
                 radius=0.0, soft_falloff=True):
    """A Blender light's values -> Light in Cycles' units (see the module docstring)."""
    if kind not in ("SUN", "POINT", "SPOT"):
        raise ValueError(f"light '{name}': kind must be SUN, POINT or SPOT, not {kind!r}")
    m = np.asarray(matrix_world, dtype=np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise ValueError(f"light '{name}': matrix_world must be a finite 4x4 matrix")
    strength = np.maximum(np.asarray(color, np.float64)[:3], 0.0) * max(float(energy), 0.0) * 2.0 ** float(exposure)
    axis = _unit(-m[:3, 2], f"light '{name}': the light's -Z axis")   # lights shine along their -Z
    if kind == "SUN":
        return Light(name, kind, tuple(strength), direction=tuple(axis))
    inten = tuple(strength * INV_4PI)
    r = max(float(radius), 0.0)
    if kind == "POINT":
        return Light(name, kind, inten, position=tuple(m[:3, 3]), radius=r, soft=bool(soft_falloff))
    return Light(name, kind, inten, position=tuple(m[:3, 3]), direction=tuple(axis), radius=r, soft=bool(soft_falloff),
                 cos_half=math.cos(min(max(float(spot_size), 0.0), math.pi) / 2.0),
                 blend=min(max(float(spot_blend), 0.0), 1.0))


def world_light(name, radiance):
    """Uniform world colour L_w -> the isotropic 'sun from above' described in the docstring."""
    return Light(name, "SUN", tuple(4.0 * math.pi * np.maximum(np.asarray(radiance, np.float64)[:3], 0.0)),
                 direction=(0.0, 0.0, -1.0), isotropic=True)


def hg_phase(cos_theta, g):
    """Henyey-Greenstein phase function, normalised to 1 over the sphere (Cycles' convention:
    g > 0 scatters forward, cos_theta between the light's propagation and the outgoing ray).
    Keeps a float32 input float32 (per-voxel work every camera change)."""
    g = float(np.clip(g, -G_LIMIT, G_LIMIT))
    c = np.asarray(cos_theta)
    c = np.clip(c if c.dtype == np.float32 else c.astype(np.float64), -1.0, 1.0)
    if abs(g) < 1e-6:
        return np.full(c.shape, INV_4PI)
    d = (1.0 + g * g) - (2.0 * g) * c
    return ((1.0 - g * g) * INV_4PI) / (d * np.sqrt(d))


def spot_factor(cos_angle, cos_half, blend):
    cos_angle = np.asarray(cos_angle)
    cos_angle = cos_angle if cos_angle.dtype == np.float32 else cos_angle.astype(np.float64)
    width = (1.0 - cos_half) * blend
    if width <= 1e-12:
        return (cos_angle > cos_half).astype(np.float64)
    x = np.clip((cos_angle - cos_half) / width, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def voxel_centres(shape, index_to_world):
    """World positions (nx, ny, nz, 3) of the voxel centres (array index -> world 4x4)."""
    m = np.asarray(index_to_world, dtype=np.float64)
    idx = np.stack(np.meshgrid(*(np.arange(n, dtype=np.float64) for n in shape), indexing="ij"), axis=-1)
    return idx @ m[:3, :3].T + m[:3, 3]


def voxel_size(index_to_world):
    """Geometric mean edge of a voxel (world units)."""
    return abs(float(np.linalg.det(np.asarray(index_to_world, np.float64)[:3, :3]))) ** (1.0 / 3.0)


def transmittance_request(light, index_to_world):
    """Core view arguments for the light's transmittance build (index space)."""
    m = np.asarray(index_to_world, dtype=np.float64)
    out = {"index_to_world": m[:3, :3].copy()}
    if light.kind == "SUN":
        d = np.linalg.solve(m[:3, :3], np.asarray(light.direction, np.float64))
        out["direction"] = d / np.linalg.norm(d)
    else:
        out["eye"] = np.linalg.solve(m[:3, :3], np.asarray(light.position, np.float64) - m[:3, 3])
    return out


def falloff(d2, radius, soft, h):
    """Fluence per unit intensity at squared distance d2 from a point/spot light of `radius`.

    Soft falloff (Blender's default): the light is a disc of radius R facing the point, as
    Cycles samples it, so 1 / (d^2 + R^2). Without it, a sphere: its solid angle times its
    radiance, 2 (1 - sqrt(1 - R^2 / d^2)) / R^2 (-> 1 / d^2 far away), held at 2 / R^2
    inside. Below a voxel the 1 / d^2 peak is replaced by its mean over the voxel (EPS2)."""
    d2 = np.asarray(d2)
    d2 = d2 if d2.dtype == np.float32 else d2.astype(np.float64)
    reg = EPS2 * h * h
    r2 = float(radius) ** 2
    if r2 <= reg or soft:
        return 1.0 / (d2 + max(r2, reg))
    x = np.clip(r2 / np.maximum(d2, r2), 0.0, 1.0)
    # 1 - sqrt(1 - x) = x / (1 + sqrt(1 - x)): no cancellation far from the light
    return 2.0 * (x / (1.0 + np.sqrt(1.0 - x))) / r2


def irradiance(light, positions, h):
    """-> (E (..., 3) unshadowed irradiance at each position, propagation unit vectors (..., 3))."""
    p = np.asarray(positions, dtype=np.float64)
    power = np.asarray(light.power, np.float64)
    if light.kind == "SUN":
        prop = np.broadcast_to(np.asarray(light.direction, np.float64), p.shape)
        return np.broadcast_to(power, p.shape), prop
    # The difference in double precision (a scene far from the origin), the rest in float32.
    r = (p - np.asarray(light.position, np.float64)).astype(np.float32)
    d2 = np.einsum("...i,...i->...", r, r)
    d = np.sqrt(d2)
    prop = r / np.maximum(d, np.float32(1e-30))[..., None]
    fall = falloff(d2, light.radius, light.soft, h)
    if light.kind == "SPOT":
        fall = fall * spot_factor(prop @ np.asarray(light.direction, np.float32), light.cos_half, light.blend)
    return fall[..., None] * power.astype(np.float32), prop


def to_eye(positions, eye=None, view_direction=None):
    """Unit vectors from each position towards the eye (perspective), or -view_direction (ortho)."""
    p = np.asarray(positions)
    if eye is None:
        return np.broadcast_to(-_unit(view_direction, "view_direction").astype(np.float32), p.shape)
    # The difference in double precision (a scene far from the origin), the rest in float32.
    w = (np.asarray(eye, np.float64) - p).astype(np.float32)
    n = np.sqrt(np.einsum("...i,...i->...", w, w))
    return w / np.maximum(n, np.float32(1e-30))[..., None]


def in_scattered(sigma_s, g, terms, positions, h, eye=None, view_direction=None):
    """sigma_s * sum_l E_l T_l p(cos theta_l): float32 (..., 3) radiance per length.

    sigma_s: (...) grey or (..., 3); terms: [(Light, T_l (...) or (..., 3))]. Runs per camera
    change, so it works in float32 and keeps a sun's constant irradiance unbroadcast."""
    p = np.asarray(positions)
    out = np.zeros(p.shape, dtype=np.float32)
    w_eye = to_eye(p, eye, view_direction)
    for light, trans in terms:
        t = np.asarray(trans, np.float32)
        t = t if t.ndim == p.ndim else t[..., None]
        if light.kind == "SUN":
            e = np.asarray(light.power, np.float32)
            cos = w_eye @ np.asarray(light.direction, np.float32)
        else:
            e, prop = irradiance(light, p, h)
            e = e.astype(np.float32)
            cos = np.einsum("...i,...i->...", prop.astype(np.float32), w_eye)
        ph = np.float32(INV_4PI) if light.isotropic else hg_phase(cos, g).astype(np.float32)[..., None]
        out += e * ph * t
    sg = np.asarray(sigma_s, np.float32)
    out *= sg if sg.ndim == p.ndim else sg[..., None]
    return np.nan_to_num(out, nan=0.0, posinf=0.0)


def influence_bound(light, box_min, box_max, sigma_s_max, g, h):
    """An upper bound of the radiance the light can add through the volume's box; below
    NEGLIGIBLE the light builds nothing."""
    lo, hi = np.asarray(box_min, np.float64), np.asarray(box_max, np.float64)
    power = float(np.max(light.power)) if len(light.power) else 0.0
    if power <= 0.0 or sigma_s_max <= 0.0:
        return 0.0
    path = float(np.linalg.norm(hi - lo)) + h
    gg = min(abs(float(g)), G_LIMIT)
    p_max = INV_4PI if light.isotropic else (1.0 + gg) * INV_4PI / (1.0 - gg) ** 2
    if light.kind == "SUN":
        e = power
    else:
        pos = np.asarray(light.position, np.float64)
        dmin = float(np.linalg.norm(np.maximum(np.maximum(lo - pos, pos - hi), 0.0)))
        e = power * float(falloff(dmin * dmin, light.radius, light.soft, h))
        if light.kind == "SPOT" and dmin > 0.0:
            centre = 0.5 * (lo + hi)
            radius = 0.5 * float(np.linalg.norm(hi - lo)) + h
            to_c = centre - pos
            dc = float(np.linalg.norm(to_c))
            if dc > radius:     # the box's bounding sphere seen from the light: a cone of half-angle asin(r/d)
                axis_angle = math.acos(float(np.clip(to_c @ np.asarray(light.direction) / dc, -1, 1)))
                cone = math.acos(float(np.clip(light.cos_half, -1, 1)))
                if axis_angle - math.asin(radius / dc) > cone:
                    return 0.0
    # Optical depth 1 at most contributes sigma_s * path (the light beam can add no more than it).
    return sigma_s_max * e * p_max * path
