"""Image files for the demo: read linear EXR, encode sRGB PNG, animated GIF, side-by-side, PSNR.

Works inside a bpy session (OpenImageIO comes from Blender's bundled modules) and needs Pillow for
PNG/GIF (installed with matplotlib in the project's venv).
"""
import math

import numpy as np


def _oiio():
    import bpy
    bpy.utils.expose_bundled_modules()  # Blender's OpenImageIO, importable in the bpy module
    import OpenImageIO
    return OpenImageIO


def read_exr(path):
    """Linear RGB float32 array (height, width, 3), top row first."""
    oiio = _oiio()
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise OSError(f"cannot read image {path}: {oiio.geterror()}")
    px = inp.read_image("float")
    inp.close()
    if px is None or np.asarray(px).ndim != 3:
        raise OSError(f"cannot read pixels of {path}")
    return np.asarray(px, np.float32)[..., :3]


def to_srgb8(linear):
    """The 'Standard' view transform: clamp to [0, 1], sRGB transfer curve, 8 bits."""
    x = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    return np.round(s * 255.0).astype(np.uint8)


def psnr(a, b, peak=1.0):
    """PSNR in dB of two linear images of the same shape (peak 1.0 = display white)."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.shape != b.shape:
        raise ValueError(f"PSNR of images with different shapes {a.shape} and {b.shape}")
    mse = float(np.mean((a - b) ** 2))
    return math.inf if mse == 0.0 else 10.0 * math.log10(peak * peak / mse)


def _pil():
    try:
        from PIL import Image, ImageDraw
    except ImportError as e:
        raise RuntimeError("Pillow is needed for PNG/GIF output: .venv/bin/python -m pip install pillow") from e
    return Image, ImageDraw


def save_png(srgb8, path):
    Image, _ = _pil()
    Image.fromarray(srgb8).save(str(path))


def save_gif(srgb8_frames, path, frame_ms):
    """Looping animated GIF; one adaptive palette per frame is fine for fog's smooth gradients."""
    if not srgb8_frames:
        raise ValueError("no frames for the GIF")
    Image, _ = _pil()
    frames = [Image.fromarray(f) for f in srgb8_frames]
    frames[0].save(str(path), save_all=True, append_images=frames[1:], duration=int(frame_ms), loop=0)


def side_by_side(panels, labels, gap=4, scale=2):
    """Panels (sRGB8 arrays of one size) in a row, enlarged by `scale`, each with a caption strip."""
    Image, ImageDraw = _pil()
    h, w = panels[0].shape[:2]
    cap = 14
    sheet = Image.new("RGB", (len(panels) * (w * scale + gap) - gap, h * scale + cap), (0, 0, 0))
    draw = ImageDraw.Draw(sheet)
    for i, (p, label) in enumerate(zip(panels, labels)):
        if p.shape[:2] != (h, w):
            raise ValueError(f"panel {label!r} is {p.shape[1]}x{p.shape[0]}, expected {w}x{h}")
        x = i * (w * scale + gap)
        sheet.paste(Image.fromarray(p).resize((w * scale, h * scale), Image.NEAREST), (x, cap))
        draw.text((x + 3, 1), label, fill=(255, 255, 255))
    return np.asarray(sheet)
