"""Bake: write each frame's atlases as EXR (OpenImageIO) and switch the images to the sequence.

After a bake the .blend renders without Python: the images are relative SEQUENCE images, the
sampler constants are keyframed, and per-frame updates are turned off for the scene.

A bake has two steps, which a render farm runs apart (docs/farms.md):
- write: for each frame of a range, build it and write its EXRs, then a small JSON record of
  the frame (RV_bake_NNNN.json: the files and the node constants of that frame). A frame is
  complete once its record exists; a frame that cannot be built stops the bake and leaves none
  of its files. Frames do not depend on each other: every frame is built from its own inputs
  (the caches only skip re-reading or rebuilding inputs that did not change), so any range can
  be written by any process into the same folder.
- switch: from the records of a range (all present), keyframe the constants and switch the
  images to the sequences. It writes no image, so it costs seconds.
"""
import json
import os

import bpy
import numpy as np

from . import handlers, names, scene_setup, state
from .build import volume_slices
from .build.volume_update import RGB_IMAGE

KINDS = ("atlas", RGB_IMAGE)   # the atlas, and the RGB transmittance one where absorption is coloured
BAKE_KEY = "rayvolume_bake"    # on the scene while baked: JSON of the bake (folder, range, enabled before)
RECORD = "RV_bake_{:04d}.json"
RECORD_VERSION = 1


class BakeError(Exception):
    """A bake that cannot go on; the message names the frame, the object or the folder."""


def _oiio():
    if hasattr(bpy.utils, "expose_bundled_modules"):
        bpy.utils.expose_bundled_modules()
    try:
        import OpenImageIO
    except ImportError:     # the bpy 4.2 wheel bundles no OpenImageIO module
        return None
    return OpenImageIO


def _write_exr_blender(path, rgba, target):
    """Without OpenImageIO: a scratch float image saved as 32-bit EXR, then removed."""
    h, w, _ = rgba.shape
    img = bpy.data.images.new("RV_bake_scratch", w, h, alpha=True, float_buffer=True)
    try:
        img.colorspace_settings.name = "Non-Color"      # the values go out as they are
        img.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).reshape(-1))
        img.filepath_raw = target
        img.file_format = "OPEN_EXR"
        img.save()
    finally:
        bpy.data.images.remove(img)
    if not os.path.isfile(target):
        raise OSError(f"cannot write {path}")


def _tmp(path):
    return f"{path}.{os.getpid()}.part"


def write_exr(path, rgba):
    """rgba (height, width, 4) float32, row 0 = bottom (Blender) -> EXR, row 0 = top. Written under
    a temporary name and renamed, so that a killed bake never leaves a truncated EXR under the
    sequence's name."""
    tmp = _tmp(path)
    try:
        oiio = _oiio()
        if oiio is None:
            _write_exr_blender(path, rgba, tmp)
        else:
            h, w, _ = rgba.shape
            out = oiio.ImageOutput.create(path)      # the format from the final name's extension
            if out is None:
                raise OSError(f"cannot create {path}: {oiio.geterror()}")
            spec = oiio.ImageSpec(w, h, 4, "float")
            spec.attribute("compression", "zip")
            # No capture date (OpenEXR's capDate, set by OpenImageIO otherwise): the same frame
            # baked twice, or by two machines, gives the same bytes (docs/farms.md).
            spec.attribute("DateTime", "")
            if not out.open(tmp, spec):
                raise OSError(f"cannot open {path}: {out.geterror()}")
            ok = out.write_image(np.ascontiguousarray(rgba[::-1]))
            out.close()
            if not ok:
                raise OSError(f"cannot write {path}")
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


# (image, node groups whose per-frame constants go with it): the ray-volume atlas, its RGB
# transmittance companion where absorption is coloured, and the dominant sun's transmittance atlas
# of lit volumes (shadows.py), where there is one.
_BAKED = (("atlas", ("sampler",)), (RGB_IMAGE, ("sampler",)), ("shadow", ("shadow_sampler", "shadow_factor")))


def _constant_sockets(grp):
    """(node name, 'inputs'|'outputs', socket index) of the per-frame constants of one group."""
    for n in grp.nodes:
        if n.name.startswith("RV_") and n.bl_idname == "ShaderNodeValue":
            yield n, "outputs", 0
        elif n.name.startswith("RV_row"):
            yield n, "inputs", 1
        elif n.name.startswith("RV_") and n.bl_idname == "ShaderNodeCombineXYZ":
            for i in range(len(n.inputs)):
                yield n, "inputs", i


def _value(v):
    try:
        return [float(x) for x in v]
    except TypeError:
        return float(v)


def _read_constants(grp):
    return [[n.name, side, i, _value(getattr(n, side)[i].default_value)] for n, side, i in _constant_sockets(grp)]


def _keyframe_constants(grp, values, f):
    for node_name, side, i, v in values:
        sock = getattr(grp.nodes[node_name], side)[i]
        sock.default_value = v
        sock.keyframe_insert("default_value", frame=f)
    if grp.animation_data and grp.animation_data.action:
        names.tag(grp.animation_data.action)


def _fcurves(idb):
    ad = idb.animation_data
    act = ad.action if ad is not None else None
    if act is None:
        return []
    if getattr(ad, "action_slot", None) is not None:     # Blender 4.4+: slotted actions
        from bpy_extras import anim_utils
        bag = anim_utils.action_get_channelbag_for_slot(act, ad.action_slot)
        return list(bag.fcurves) if bag is not None else []
    return list(act.fcurves)


def _hold_keys(grp):
    """Constant keys: a sub-frame (motion blur) shows the frame's image, so it needs that frame's
    constants, not a blend with the next frame's (a grid size between two sizes reads garbage)."""
    for fc in _fcurves(grp):
        for kp in fc.keyframe_points:
            kp.interpolation = "CONSTANT"


def _image_file(kind, src, f):
    return f"{names.per_volume(kind, src)}_{f:04d}.exr"


def _farm_path(path):
    """A relative path where the file is saved (farms copy only relative dependencies, docs/farms.md)."""
    if bpy.data.filepath:
        try:
            return bpy.path.relpath(path)
        except ValueError:      # another drive (Windows): it cannot be relative
            return path
    return path


def _part(scene, hull, collection, kind):
    """The hull's volume's datablock of this kind (found by ids, whatever it is called now)."""
    return state.part(collection, scene, hull.get(names.VOLUME_KEY), kind)


def _switch_to_sequence(scene, hull, image_kind, sampler_kind, folder, start, end):
    src = hull[names.SOURCE_KEY]
    img = _part(scene, hull, bpy.data.images, image_kind)
    if img is None:
        return
    img.source = "SEQUENCE"
    img.filepath = _farm_path(os.path.join(folder, _image_file(image_kind, src, start)))
    img.colorspace_settings.name = "Non-Color"
    img.alpha_mode = "CHANNEL_PACKED"
    grp = _part(scene, hull, bpy.data.node_groups, sampler_kind)
    for n in grp.nodes:
        if n.bl_idname == "ShaderNodeTexImage":
            n.image_user.frame_start = start
            n.image_user.frame_duration = end - start + 1
            n.image_user.frame_offset = start - 1
            n.image_user.use_auto_refresh = True


def sliced_volumes(scene):
    """Names of the volumes drawn as translucent slices (Overlapping Volumes: SLICES)."""
    return sorted(o[volume_slices.GUEST_KEY] for o in scene.objects
                  if names.tagged(o) and volume_slices.GUEST_KEY in o)


def is_baked(scene):
    return scene.get(BAKE_KEY) is not None


def unbake(scene):
    """Back to live: the images generated again, the keyframes gone, per-frame updates as they were
    before the bake. For Set Up, Bake and Remove after a bake (the files stay on disk)."""
    rec = scene.get(BAKE_KEY)
    for hull in scene_setup.hulls(scene):
        for image_kind, group_kinds in _BAKED:
            img = _part(scene, hull, bpy.data.images, image_kind)
            if img is not None and img.source != "GENERATED":
                img.source = "GENERATED"
                img.filepath = ""
            for kind in group_kinds:
                grp = _part(scene, hull, bpy.data.node_groups, kind)
                if grp is None or grp.animation_data is None:
                    continue
                act = grp.animation_data.action
                grp.animation_data_clear()
                if act is not None and names.tagged(act) and act.users == 0:
                    bpy.data.actions.remove(act)
    if rec is not None:
        try:
            enabled = bool(json.loads(rec).get("enabled", True))
        except (ValueError, AttributeError):
            enabled = True
        scene.rayvolume.enabled = enabled
        del scene[BAKE_KEY]


def resolve_folder(folder):
    """The bake folder as an absolute path; BakeError for a relative one in an unsaved file (it would
    resolve against the process's working directory)."""
    if not folder:
        raise BakeError("no bake folder given")
    if folder.startswith("//") and not bpy.data.filepath:
        raise BakeError(f"the bake folder '{folder}' is relative to the .blend file, which is not saved yet: "
                        "save the file first, or choose an absolute folder")
    return os.path.normpath(bpy.path.abspath(folder))


def _check_writable(folder):
    try:
        os.makedirs(folder, exist_ok=True)
        probe = os.path.join(folder, f".rv_probe_{os.getpid()}")
        with open(probe, "w"):
            pass
        os.remove(probe)
    except OSError as e:
        raise BakeError(f"cannot write into the bake folder {folder}: {e.strerror or e}") from None


def _check_bakeable(scene):
    sliced = sliced_volumes(scene)
    if sliced:
        # The slices are regenerated from the camera every frame: a baked file (no Python) would
        # keep one frame's slices. The joint ray-volume bakes like any other.
        raise BakeError(f"{', '.join(sliced)}: drawn as translucent slices, which follow the camera every "
                        "frame and cannot be baked; set Overlapping Volumes to Joint Ray-Volume and Set Up "
                        "again before baking")
    hulls = scene_setup.hulls(scene)
    if not hulls:
        raise BakeError(f"scene '{scene.name}' has no set-up volume to bake")
    return hulls


def _write_frame(scene, context, hulls, folder, f):
    """Build frame f and write its EXRs, then its record. -> images written. BakeError (and none
    of this frame's files left) when a volume cannot be built."""
    errors = scene_setup.errors(scene)
    del errors[:]
    scene.frame_set(f)
    handlers.update_scene(scene, context.evaluated_depsgraph_get())
    if errors:     # the bake stops: the handler's "update skipped" advice is not for it
        raise BakeError(f"frame {f}: {'; '.join(e.removesuffix(scene_setup.SKIPPED) for e in errors)}")
    record = {"version": RECORD_VERSION, "frame": f, "volumes": {}}
    done = []
    try:
        for hull in hulls:
            src = hull[names.SOURCE_KEY]
            entry = record["volumes"][src] = {"images": [], "constants": {}}
            for image_kind, group_kinds in _BAKED:
                img = _part(scene, hull, bpy.data.images, image_kind)
                if img is None:     # e.g. no volume shadow here
                    continue
                w, h = img.size
                px = np.empty(w * h * 4, dtype=np.float32)
                img.pixels.foreach_get(px)
                name = _image_file(image_kind, src, f)
                try:
                    write_exr(os.path.join(folder, name), px.reshape(h, w, 4))
                except OSError as e:
                    raise BakeError(f"frame {f}: {e}") from None
                done.append(name)
                entry["images"].append(name)
                for kind in group_kinds:
                    grp = _part(scene, hull, bpy.data.node_groups, kind)
                    if grp is not None:
                        entry["constants"][grp.name] = _read_constants(grp)
        path = os.path.join(folder, RECORD.format(f))
        with open(_tmp(path), "w") as fh:
            json.dump(record, fh, sort_keys=True)
        os.replace(_tmp(path), path)
    except BaseException:
        for name in done:       # half a frame is no frame
            try:
                os.remove(os.path.join(folder, name))
            except OSError:
                pass
        raise
    return len(done)


def write(context, start, end, folder):
    """Write frames start..end into folder (absolute). -> images written. Touches no datablock
    beyond what a frame change does, so many processes can write disjoint ranges at once."""
    scene = context.scene
    if end < start:
        raise BakeError(f"frame_end {end} is before frame_start {start}")
    hulls = _check_bakeable(scene)
    _check_writable(folder)
    unbake(scene)       # a baked scene's images are sequences, which cannot take new pixels
    wm = context.window_manager
    wm.progress_begin(start, end)
    written = 0
    keep = scene.frame_current
    try:
        for f in range(start, end + 1):
            written += _write_frame(scene, context, hulls, folder, f)
            wm.progress_update(f)
            if bpy.app.background:
                print(f"rayvolume bake: frame {f} ({f - start + 1}/{end - start + 1})", flush=True)
    finally:
        wm.progress_end()
        scene.frame_set(keep)
    return written


def _load_record(folder, f):
    path = os.path.join(folder, RECORD.format(f))
    try:
        with open(path) as fh:
            rec = json.load(fh)
    except FileNotFoundError:
        return None, f"frame {f}: not baked ({RECORD.format(f)} missing)"
    except (OSError, ValueError) as e:
        return None, f"frame {f}: unreadable record {RECORD.format(f)}: {e}"
    if rec.get("version") != RECORD_VERSION or rec.get("frame") != f:
        return None, f"frame {f}: {RECORD.format(f)} is from another version of the add-on; bake again"
    return rec, None


def check(scene, start, end, folder):
    """-> list of problems (one line each, naming the frame) with the bake of start..end in folder
    (absolute); empty when every frame of every set-up volume is there."""
    problems = []
    srcs = [h[names.SOURCE_KEY] for h in scene_setup.hulls(scene)]
    if not srcs:
        return [f"scene '{scene.name}' has no set-up volume"]
    for f in range(start, end + 1):
        rec, err = _load_record(folder, f)
        if err:
            problems.append(err)
            continue
        for src in srcs:
            entry = rec["volumes"].get(src)
            if entry is None:
                problems.append(f"frame {f}: {src} not baked")
                continue
            for name in entry["images"]:
                if not os.path.isfile(os.path.join(folder, name)):
                    problems.append(f"frame {f}: {name} missing")
    return problems


def switch(context, start, end, folder):
    """Switch the scene to the baked sequences of start..end in folder (absolute), all of which must
    be there (BakeError names the first missing frame). Writes no image."""
    scene = context.scene
    if end < start:
        raise BakeError(f"frame_end {end} is before frame_start {start}")
    hulls = _check_bakeable(scene)
    problems = check(scene, start, end, folder)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise BakeError(f"incomplete bake in {folder}: {problems[0]}{more}")
    records = {f: _load_record(folder, f)[0] for f in range(start, end + 1)}
    for f, rec in records.items():      # all checked before anything changes
        for entry in rec["volumes"].values():
            for grp_name, values in entry["constants"].items():
                grp = bpy.data.node_groups.get(grp_name)
                gone = [v[0] for v in values if grp is not None and grp.nodes.get(v[0]) is None]
                if grp is None or not names.tagged(grp) or gone:
                    raise BakeError(f"frame {f}: {grp_name} is not as it was when the frame was baked (Set Up "
                                    "changed since): bake again")
    unbake(scene)
    enabled = scene.rayvolume.enabled
    touched = {}
    for f, rec in records.items():
        for entry in rec["volumes"].values():
            for grp_name, values in entry["constants"].items():
                grp = bpy.data.node_groups[grp_name]
                _keyframe_constants(grp, values, f)
                touched[grp.name] = grp
    for grp in touched.values():
        _hold_keys(grp)
    for hull in hulls:
        for image_kind, group_kinds in _BAKED:
            _switch_to_sequence(scene, hull, image_kind, group_kinds[0], folder, start, end)
    scene[BAKE_KEY] = json.dumps({"folder": _farm_path(folder), "start": start, "end": end, "enabled": enabled})
    scene.rayvolume.enabled = False   # baked: the handlers must not overwrite the sequence
    scene.frame_set(scene.frame_current)


def bake(context, start, end, folder):
    """Write start..end and switch to it (the one-machine bake). -> images written."""
    folder = resolve_folder(folder)
    written = write(context, start, end, folder)
    switch(context, start, end, folder)
    return written
