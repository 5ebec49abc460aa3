"""PNG frames -> MP4 (H.264) with Blender's own FFmpeg, through a throw-away sequencer scene.

No ffmpeg binary needed: the bpy wheel links FFmpeg. Returns None (and says why) where it cannot.
"""
from pathlib import Path

import bpy


def write_mp4(pngs, path, size, fps):
    if not pngs:
        raise ValueError("no frames for the video")
    sc = bpy.data.scenes.new("RV_demo_video")
    try:
        ed = sc.sequence_editor_create()
        strips = ed.strips if hasattr(ed, "strips") else ed.sequences  # renamed in Blender 5.0
        strip = strips.new_image(name="frames", filepath=str(pngs[0]), channel=1, frame_start=1)
        for p in pngs[1:]:
            strip.elements.append(Path(p).name)  # same folder as the first frame
        sc.frame_start, sc.frame_end = 1, len(pngs)
        # H.264 needs even dimensions; the strip is fitted to the (at most 1 px larger) frame.
        sc.render.resolution_x, sc.render.resolution_y = size[0] + size[0] % 2, size[1] + size[1] % 2
        sc.render.resolution_percentage = 100
        sc.render.fps = max(1, round(fps))
        sc.view_settings.view_transform = "Standard"  # the PNGs are display-ready already
        im = sc.render.image_settings
        if hasattr(im, "media_type"):  # Blender 5.0: video formats are listed under media type VIDEO
            im.media_type = "VIDEO"
        try:
            im.file_format = "FFMPEG"
        except TypeError:
            print("[demo] this Blender has no FFmpeg output; MP4 skipped (the GIF has the animation)")
            return None
        sc.render.ffmpeg.format, sc.render.ffmpeg.codec = "MPEG4", "H264"
        sc.render.ffmpeg.constant_rate_factor = "HIGH"
        sc.render.filepath = str(path)
        sc.render.use_file_extension = False
        bpy.ops.render.render(animation=True, scene=sc.name)
    finally:
        bpy.data.scenes.remove(sc)
    return Path(path) if Path(path).is_file() else None
