"""tools/demo.py: argument checks, frame choice, image helpers, and one tiny end-to-end run."""
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))
import demo  # noqa: E402
import imaging  # noqa: E402


@pytest.mark.parametrize("start,end,count", [(1, 50, 8), (1, 48, 8), (5, 9, 20), (1, 1, 3), (1, 24, 1)])
def test_pick_frames_even_steps_inside_the_range(start, end, count):
    frames, step = demo.pick_frames(start, end, count)
    assert frames[0] == start and all(start <= f <= end for f in frames)
    assert len(frames) == min(count, end - start + 1)
    assert all(b - a == step for a, b in zip(frames, frames[1:]))


def test_pick_frames_spans_the_shot():
    frames, _ = demo.pick_frames(1, 50, 8)
    assert frames[-1] == 50  # the fog sample is 50 frames so the default 8 reach its last one


@pytest.mark.parametrize("bad", ["160", "160x", "x90", "axb", "8x8", "100000x10"])
def test_bad_size_is_refused(bad):
    with pytest.raises(Exception, match="size"):
        demo.parse_size(bad)


def test_size_parses():
    assert demo.parse_size("320X180") == (320, 180)


def test_psnr():
    a = np.zeros((4, 4, 3))
    assert math.isinf(imaging.psnr(a, a))
    assert imaging.psnr(a, a + 0.1) == pytest.approx(20.0)
    with pytest.raises(ValueError, match="shape"):
        imaging.psnr(a, np.zeros((4, 5, 3)))


def test_srgb_encoding_matches_the_standard_view_transform():
    out = imaging.to_srgb8(np.array([-1.0, 0.0, 0.0031308, 0.18, 0.5, 1.0, 7.0]))
    assert list(out[[0, 1, 5, 6]]) == [0, 0, 255, 255]
    assert out[3] == 118 and out[4] == 188  # sRGB of 18% grey and of 0.5
    assert np.all(np.diff(out.astype(int)) >= 0)


def run_demo(*args):
    return subprocess.run([sys.executable, str(REPO / "tools" / "demo.py"), *map(str, args)],
                          capture_output=True, text=True, timeout=900)


def test_missing_scene_is_a_clear_error(tmp_path):
    p = run_demo("--blend", tmp_path / "nope.blend", "--out", tmp_path)
    assert p.returncode != 0 and "nope.blend not found" in p.stderr


def test_bad_frames_argument_is_a_clear_error(tmp_path):
    p = run_demo("--frames", "0", "--out", tmp_path)
    assert p.returncode == 2 and "positive integer" in p.stderr


def test_compare_frame_outside_the_shot_is_a_clear_error(tmp_path):
    p = run_demo("--compare-frame", 9999, "--out", tmp_path)
    assert p.returncode != 0 and "outside the scene's frames" in p.stderr


def test_tiny_demo_end_to_end(tmp_path):
    """3 frames at 48x27 through the add-on: files written, progress printed, close to Cycles."""
    p = run_demo("--frames", 3, "--size", "48x27", "--cycles-samples", 16, "--out", tmp_path)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    progress = re.findall(r"\[demo\] frame (\d)/3 ", p.stdout)
    assert progress == ["1", "2", "3"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    frames = summary["frames"]
    assert len(frames) == 3
    pngs = []
    for f in frames:
        exr, png = tmp_path / "frames" / f"eevee_{f:04d}.exr", tmp_path / "frames" / f"eevee_{f:04d}.png"
        assert imaging.read_exr(exr).shape == (27, 48, 3)
        pngs.append(png)
    from PIL import Image
    frames_px = [np.asarray(Image.open(p)) for p in pngs]
    assert not np.array_equal(frames_px[0], frames_px[-1]), "the camera moved: frames must differ"
    gif = Image.open(tmp_path / "fog_trees.gif")
    assert gif.n_frames == 3
    assert (tmp_path / "fog_trees.mp4").stat().st_size > 1000
    sheet = Image.open(tmp_path / f"compare_{summary['compare_frame']:04d}.png")
    assert sheet.width > 3 * 2 * 48  # three panels, enlarged
    # The add-on must beat Eevee's own volumetrics and meet the add-on's bar (issue 3: 38 dB).
    assert summary["eevee_rayvolume_psnr_db"] >= 38.0, summary
    assert summary["eevee_rayvolume_psnr_db"] > summary["eevee_native_psnr_db"], summary
    # What Quality = Auto chose for each volume, and why, is recorded.
    assert summary["quality"] == "AUTO" and summary["choices"] and all(summary["choices"].values()), summary
