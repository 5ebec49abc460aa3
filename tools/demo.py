"""The demo: the fog fly-through rendered by Eevee with the rayvolume add-on, next to Cycles.

    .venv/bin/python tools/demo.py [--frames 8] [--size 160x90] [--out out] [--blend FILE]
    make demo DEMO_ARGS="--frames 24 --size 320x180"

Renders in background mode, printing a line per frame, and writes into --out:
  frames/eevee_NNNN.exr (linear) and .png   the add-on's Eevee animation
  <scene>.gif, <scene>.mp4                  the animation (GIF loops; MP4 with Blender's FFmpeg)
  compare_NNNN.png                          Eevee's own volumetrics | Eevee + add-on | Cycles, one frame
  compare_NNNN_*.exr                        the linear images the PSNR figures come from
  summary.json                              frames, timings, PSNR against Cycles
The Cycles reference renders the scene after bpy.ops.rayvolume.remove(): the untouched scene, so the
reference cannot be affected by anything the add-on created.
"""
import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import bpy

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tools"))
import imaging  # noqa: E402
import video  # noqa: E402

DEFAULT_BLEND = REPO / "blend_samples" / "fog_trees.blend"


def parse_size(text):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT, e.g. 160x90, got {text!r}")
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"size {w}x{h} out of range 16..4096")
    return w, h


def positive(text):
    n = int(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"need a positive integer, got {text}")
    return n


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=positive, default=8, help="frames to render, spread over the shot")
    ap.add_argument("--size", type=parse_size, default=(160, 90), help="WIDTHxHEIGHT (default 160x90)")
    ap.add_argument("--out", type=Path, default=REPO / "out", help="output folder (default out/)")
    ap.add_argument("--blend", type=Path, default=DEFAULT_BLEND, help="scene (default the fog fly-through)")
    ap.add_argument("--compare-frame", type=int, default=None,
                    help="frame for the Cycles comparison (default the middle rendered frame)")
    ap.add_argument("--cycles-samples", type=positive, default=128)
    ap.add_argument("--no-native", action="store_true", help="skip the Eevee-volumetrics panel")
    ap.add_argument("--interpolation", choices=["LINEAR", "CUBIC"], default=None,
                    help="the add-on's interpolation on the wavefront (default: the scene's setting)")
    ap.add_argument("--subgrid", type=int, choices=[1, 3], default=None,
                    help="1 or 3 (the paper's 3x denser shell lattice; default: the scene's setting)")
    return ap.parse_args(argv)


def pick_frames(start, end, count):
    """`count` frames spread evenly from start to end with one step, so the GIF plays at even speed."""
    if count == 1 or end <= start:
        return [start], 1
    step = max(1, (end - start) // (count - 1))
    frames = [f for f in range(start, end + 1, step)][:count]
    return frames, step


def log(msg):
    print(f"[demo] {msg}", flush=True)


def enable_addon():
    """The add-on from the source tree, as a plain package (no installation needed)."""
    sys.path.insert(0, str(REPO))
    import addon
    addon.register()
    return addon


def set_output(scene, engine, size, exr_path):
    from samplegen.render_settings import eevee_engine_name  # noqa: import after sys.path set-up
    scene.render.engine = eevee_engine_name() if engine == "EEVEE" else "CYCLES"
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    s = scene.render.image_settings
    s.file_format, s.color_depth, s.color_mode = "OPEN_EXR", "32", "RGB"
    scene.render.use_file_extension = True
    scene.render.filepath = str(exr_path)


def render_animation(scene, frames, step, size, folder):
    """Eevee with the add-on, through render(animation=True): the add-on's per-frame handlers run."""
    set_output(scene, "EEVEE", size, folder / "eevee_")
    scene.frame_start, scene.frame_end, scene.frame_step = frames[0], frames[-1], step
    clock = {"t": time.time(), "n": 0}

    def on_write(sc, *_):
        clock["n"] += 1
        now = time.time()
        log(f"frame {clock['n']}/{len(frames)} (scene frame {sc.frame_current}) rendered in "
            f"{now - clock['t']:.1f} s")
        clock["t"] = now

    bpy.app.handlers.render_write.append(on_write)
    try:
        bpy.ops.render.render(animation=True)
    finally:
        bpy.app.handlers.render_write.remove(on_write)
    paths = [folder / f"eevee_{f:04d}.exr" for f in frames]
    missing = [p.name for p in paths if not p.exists()]
    if missing:
        raise RuntimeError(f"Eevee did not write frames {missing}")
    return paths


def render_still(scene, engine, frame, size, path):
    set_output(scene, engine, size, path)
    scene.frame_set(frame)
    scene.render.use_file_extension = False
    bpy.ops.render.render(write_still=True)
    return imaging.read_exr(path)


def configure_cycles_reference(scene, samples):
    """Cycles as ground truth for emission-absorption (docs/method.md s.4): CPU, biased ray marching."""
    c = scene.cycles
    c.device, c.samples = "CPU", samples
    c.use_denoising, c.use_adaptive_sampling = False, False
    c.volume_biased, c.volume_step_rate = True, 0.25
    c.pixel_filter_type, c.filter_width = "BOX", 1.0
    scene.render.filter_size = 1.0


def main(argv):
    args = parse_args(argv)
    sys.path.insert(0, str(REPO / "blend_samples"))
    if not args.blend.is_file():
        sys.exit(f"demo: scene {args.blend} not found (make it with blend_samples/make_samples.py)")
    t0 = time.time()
    out = args.out.resolve()
    (out / "frames").mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.open_mainfile(filepath=str(args.blend))
    scene = bpy.context.scene
    if scene.camera is None:
        sys.exit(f"demo: scene {args.blend.name} has no camera")
    frames, step = pick_frames(scene.frame_start, scene.frame_end, args.frames)
    compare = args.compare_frame if args.compare_frame is not None else frames[len(frames) // 2]
    if not scene.frame_start <= compare <= scene.frame_end:
        sys.exit(f"demo: --compare-frame {compare} is outside the scene's frames "
                 f"{scene.frame_start}..{scene.frame_end}")
    log(f"{args.blend.name}: frames {frames} at {args.size[0]}x{args.size[1]}, compare frame {compare}")

    try:
        enable_addon()
    except ImportError as e:  # e.g. the core is not built: `make core`
        sys.exit(f"demo: cannot load the add-on from {REPO / 'addon'}: {e}")
    if args.interpolation:
        scene.rayvolume.interpolation = args.interpolation
    if args.subgrid:
        scene.rayvolume.subgrid = args.subgrid
    scene.frame_set(frames[0])
    t = time.time()
    result = bpy.ops.rayvolume.setup()
    if result != {"FINISHED"} or not scene.rayvolume.is_setup:
        sys.exit(f"demo: rayvolume.setup() failed ({result}); see the messages above")
    log(f"add-on set up in {time.time() - t:.2f} s: {scene.rayvolume.voxels_built} of "
        f"{scene.rayvolume.voxels_total} voxels built (the first Eevee frame also compiles shaders)")

    t = time.time()
    exrs = render_animation(scene, frames, step, args.size, out / "frames")
    t_anim = time.time() - t
    srgb = [imaging.to_srgb8(imaging.read_exr(p)) for p in exrs]
    for p, img in zip(exrs, srgb):
        imaging.save_png(img, p.with_suffix(".png"))
    gif = out / f"{args.blend.stem}.gif"
    fps = max(scene.render.fps, 1) / step  # real time: each demo frame stands for `step` scene frames
    imaging.save_gif(srgb, gif, frame_ms=1000.0 / fps)
    mp4 = video.write_mp4([p.with_suffix(".png") for p in exrs], out / f"{args.blend.stem}.mp4", args.size, fps)
    log(f"animation: {len(frames)} frames in {t_anim:.1f} s -> {gif}" + (f", {mp4}" if mp4 else ""))

    # The comparison frame: Eevee + add-on, then the untouched scene in Eevee and in Cycles.
    base = out / f"compare_{compare:04d}"
    t = time.time()
    if compare in frames:  # the animation's own frame: the comparison covers the per-frame update path
        shutil.copyfile(exrs[frames.index(compare)], f"{base}_eevee_rayvolume.exr")
        eevee_rv = imaging.read_exr(f"{base}_eevee_rayvolume.exr")
    else:
        eevee_rv = render_still(scene, "EEVEE", compare, args.size, Path(f"{base}_eevee_rayvolume.exr"))
    choices = _choices(scene)       # before Remove forgets the state
    bpy.ops.rayvolume.remove()
    panels, labels, figures = [], [], {}
    if not args.no_native:
        native = render_still(scene, "EEVEE", compare, args.size, Path(f"{base}_eevee_native.exr"))
    configure_cycles_reference(scene, args.cycles_samples)
    cycles = render_still(scene, "CYCLES", compare, args.size, Path(f"{base}_cycles.exr"))
    figures["eevee_rayvolume_psnr_db"] = imaging.psnr(eevee_rv, cycles)
    if not args.no_native:
        figures["eevee_native_psnr_db"] = imaging.psnr(native, cycles)
        panels.append(imaging.to_srgb8(native))
        labels.append(f"Eevee volumetrics {figures['eevee_native_psnr_db']:.1f} dB")
    panels += [imaging.to_srgb8(eevee_rv), imaging.to_srgb8(cycles)]
    labels += [f"Eevee + rayvolume {figures['eevee_rayvolume_psnr_db']:.1f} dB", "Cycles (reference)"]
    imaging.save_png(imaging.side_by_side(panels, labels), Path(f"{base}.png"))
    log(f"comparison frame {compare} in {time.time() - t:.1f} s -> {base}.png")
    for k, v in figures.items():
        log(f"{k.replace('_psnr_db', '')} vs Cycles: PSNR {v:.2f} dB (linear EXR, peak 1.0)")

    summary = {"blend": args.blend.name, "frames": frames, "size": list(args.size), "compare_frame": compare,
               "quality": scene.rayvolume.quality,
               "interpolation": scene.rayvolume.interpolation, "subgrid": scene.rayvolume.subgrid,
               "choices": choices,
               "cycles_samples": args.cycles_samples, "cycles_volume": "biased, step rate 0.25",
               "animation_seconds": round(t_anim, 1), "total_seconds": round(time.time() - t0, 1),
               **{k: round(v, 2) for k, v in figures.items()}}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    log(f"done in {summary['total_seconds']} s; outputs in {out}")
    return summary


def _choices(scene):
    """What each volume's last build used (Quality = Auto decides per volume and frame)."""
    from addon.blender import state
    return {vs.name: vs.choice.reason for vs in state.of_scene(scene, create=False).volumes.values()
            if vs.choice is not None}


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
