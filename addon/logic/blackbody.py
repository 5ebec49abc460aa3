"""Blackbody colour (linear Rec.709), as Cycles' Principled Volume uses it.

Cycles normalises the blackbody colour by its luminance and scales by an intensity from the
Stefan-Boltzmann law, so only the chromaticity matters here. It is computed from Planck's law
against the CIE 1931 observer in the multi-lobe Gaussian fit of Wyman, Sloan and Shirley (2013).
"""
import numpy as np

_LAMBDA = np.linspace(380e-9, 780e-9, 81)
_L_NM = _LAMBDA * 1e9


def _g(x, mu, s1, s2):
    s = np.where(x < mu, s1, s2)
    return np.exp(-0.5 * ((x - mu) / s) ** 2)


_XBAR = 1.056 * _g(_L_NM, 599.8, 37.9, 31.0) + 0.362 * _g(_L_NM, 442.0, 16.0, 26.7) \
    - 0.065 * _g(_L_NM, 501.1, 20.4, 26.2)
_YBAR = 0.821 * _g(_L_NM, 568.8, 46.9, 40.5) + 0.286 * _g(_L_NM, 530.9, 16.3, 31.1)
_ZBAR = 1.217 * _g(_L_NM, 437.0, 11.8, 36.0) + 0.681 * _g(_L_NM, 459.0, 26.0, 13.8)
_XYZ_TO_REC709 = np.array([[3.2404542, -1.5371385, -0.4985314],
                           [-0.9692660, 1.8760108, 0.0415560],
                           [0.0556434, -0.2040259, 1.0572252]])
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])

# Tabulate once; per-voxel colours are interpolated from the table (fast for big grids).
_T_TABLE = np.geomspace(800.0, 40000.0, 512)


def _planck_rgb(temps):
    h, c, k = 6.62607015e-34, 2.99792458e8, 1.380649e-23
    lam = _LAMBDA[None, :]
    t = np.asarray(temps, dtype=np.float64)[:, None]
    spec = 1.0 / (lam ** 5 * np.expm1(np.minimum(h * c / (lam * k * t), 700.0)))
    xyz = np.stack([(spec * b).sum(1) for b in (_XBAR, _YBAR, _ZBAR)], axis=1)
    rgb = np.maximum(xyz @ _XYZ_TO_REC709.T, 0.0)
    return rgb / np.maximum(rgb @ LUMINANCE, 1e-300)[:, None]


_RGB_TABLE = _planck_rgb(_T_TABLE)


def normalised_rgb(temperature):
    """Blackbody colour with luminance 1, for temperatures in kelvin (array)."""
    t = np.clip(np.asarray(temperature, dtype=np.float64), _T_TABLE[0], _T_TABLE[-1])
    x = np.log(t)
    xs = np.log(_T_TABLE)
    return np.stack([np.interp(x, xs, _RGB_TABLE[:, i]) for i in range(3)], axis=-1)
