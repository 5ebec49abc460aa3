"""The add-on's runtime state: one SceneState per scene, one VolumeState per volume, keyed by an
identity stored on the datablocks (not by their names), and the one place that forgets it.

Identity: a custom property (names.ID_KEY, a random hex string) written at Set Up on each Volume
object and on the scene. Renaming keeps it; Shift+D copies it, so `dedupe()` finds two objects of
one scene carrying the same id and gives the copy a new one. The datablocks the add-on makes for a
volume carry the scene's and the volume's ids and their kind (names.SCENE_KEY, VOLUME_KEY,
KIND_KEY); `part()` finds them by those, never by name.

What the state holds is runtime only (caches, last inputs keys, counters, stats): after a file is
opened it is empty and the next refresh rebuilds. It never holds a bpy datablock (undo and file
loads free them), only ids, names, numbers and numpy arrays. An overlap group's state is its
anchor's VolumeState (the joint cache, the joint inputs key); a slices guest keeps its slice keys
and stats in its own VolumeState.
"""
import uuid

import bpy

from . import names


class VolumeState:
    """Everything the build modules remember about one volume between frames."""

    def __init__(self, volume_id):
        self.id = volume_id
        self.name = ""              # the object's name when last seen (reports only)
        # volume_update
        self.last_key = None        # inputs key of the last build (a joint group's: its anchor's)
        self.grid_cache = None      # (data key, read result, extinction, emission, warnings)
        self.scaled_cache = None    # (extinction, emission, new shape, resampled result)
        self.pixels = {}            # image kind -> reused flat float32 buffer of its atlas
        self.a2o = None             # array index -> object 4x4 of the last build (mesh maps, slices)
        self.shape = None           # grid shape of the last build (slices read their host's)
        self.last_stats = None      # stats dict of the last build
        self.quality = {}           # Quality = Auto's cache (the medium's statistics and their key)
        self.choice = None          # quality.Choice of the last build (the panel shows its reason)
        # joint_volumes (on the group's anchor)
        self.joint_cache = None     # (media key, JointFrame, extinction, emission)
        # lights_update
        self.media = None           # (key, media dict of material_eval.evaluate_media)
        self.trans = {}             # light name -> (key, T_l, build serial)
        self.centres = None         # (key, voxel centres in world space)
        self.light_stats = []       # [{"light", "status", "time"}] of the last update (panel)
        self.dominant = None        # (Light, T_l, build serial) of the strongest shadowing sun
        self.last_a2w = None        # array index -> world of the last lit update (shadows)
        # shadows
        self.shadow_written = None  # build serial of the T_sun last written
        # volume_slices (this volume as a guest)
        self.slice_key = None       # inputs key of the last slices update
        self.medium_key = None      # media key of the uploaded medium atlas
        self.medium_scale = 1.0     # S of that atlas (extinction = S (1 - alpha))
        self.slice_stats = None     # stats of the last slices update
        # datablocks found by identity: (collection name, kind) -> datablock name (a cache, verified)
        self.parts = {}


class SceneState:
    """Per scene: its volumes' states, counters for tests and diagnostics, handler errors."""

    def __init__(self, scene_id):
        self.id = scene_id
        self.volumes = {}           # volume id -> VolumeState
        self.build_count = 0        # ray-volume builds so far
        self.core_calls = 0         # of which reached the core (a volume wholly out of view does not)
        self.light_build_count = 0  # light transmittance builds so far
        self.slice_updates = 0      # slice geometry updates so far
        self.errors = []            # from handler runs (no operator to report to); shown in the panel
        self.copies = {}            # volume id -> name of the volume it was copied from (Set Up reports it)
        self.compositing = None     # (direct?, why not) of the last render (build/compositing.py)

    def volume(self, volume_id):
        vs = self.volumes.get(volume_id)
        if vs is None:
            vs = self.volumes[volume_id] = VolumeState(volume_id)
        return vs


_scenes = {}    # scene id -> SceneState


def new_id():
    return uuid.uuid4().hex[:16]


def identity(idblock, create=False):
    """The id stored on a scene or object; with create, one is written if it has none."""
    v = idblock.get(names.ID_KEY)
    if isinstance(v, str) and v:
        return v
    if not create:
        return None
    v = idblock[names.ID_KEY] = new_id()
    return v


def renew(idblock):
    """A new id for a copy that carried another datablock's id."""
    idblock[names.ID_KEY] = new_id()
    return idblock[names.ID_KEY]


def of_scene(scene, create=True):
    """The scene's state (its id is written first if it has none and create is set)."""
    sid = identity(scene, create=create)
    if sid is None:
        return SceneState("")       # a scene never set up: a throwaway state
    ss = _scenes.get(sid)
    if ss is None:
        ss = _scenes[sid] = SceneState(sid)
    return ss


def of_volume(scene, obj):
    """The volume's state in its scene (ids written first where missing)."""
    ss = of_scene(scene)
    vs = ss.volume(identity(obj, create=True))
    vs.name = obj.name
    return vs


def dedupe(scene, objects):
    """Objects of one scene that carry the same id (Shift+D copies custom properties): the one our
    hull is parented to (else the first by name) keeps it, the others get new ids. -> [(copy,
    original)] of the copies renewed."""
    sid = identity(scene)
    owner = {}
    for o in scene.objects:
        if names.tagged(o) and o.get(names.SCENE_KEY) == sid and o.get(names.KIND_KEY) == "hull" \
                and o.parent is not None:
            owner[o.get(names.VOLUME_KEY)] = o.parent
    seen, out = {}, []
    for o in sorted(objects, key=lambda x: (x is not owner.get(identity(x)), x.name)):
        vid = identity(o)
        if vid is None:
            continue
        if vid in seen:
            of_scene(scene).copies[renew(o)] = seen[vid].name
            out.append((o, seen[vid]))
        else:
            seen[vid] = o
    return out


def volumes_by_id(scene):
    """-> {volume id: Volume object} of the scene's volumes that carry one."""
    return {identity(o): o for o in scene.objects if o.type == "VOLUME" and identity(o) is not None}


def hulls(scene):
    """The scene's hull objects (one per volume or overlap group that has a ray-volume)."""
    return [o for o in scene.objects if names.tagged(o) and names.SOURCE_KEY in o]


def part(collection, scene, volume_id, kind):
    """The datablock of `collection` (bpy.data.images, ...) that the add-on made for this scene's
    volume, of this kind, or None. Found by the ids it carries, whatever it is called now."""
    sid = identity(scene)
    if sid is None or volume_id is None:
        return None
    vs = of_scene(scene).volume(volume_id)
    ck = (collection.rna_type.identifier, kind)
    name = vs.parts.get(ck)
    db = collection.get(name) if name is not None else None
    if db is not None and names.is_part(db, sid, volume_id, kind):
        return db
    for db in collection:
        if names.is_part(db, sid, volume_id, kind):
            vs.parts[ck] = db.name
            return db
    vs.parts.pop(ck, None)
    return None


def own(db, scene, volume_id, kind):
    """Mark a new datablock as this scene's volume's part of this kind (tagged as ours)."""
    names.tag(db)
    names.mark_part(db, identity(scene, create=True), volume_id, kind)
    return db


def forget(scene=None, volume_id=None):
    """The one place state is dropped: one volume of a scene, a whole scene, or (no scene) all."""
    if scene is None:
        _scenes.clear()
        return
    sid = scene if isinstance(scene, str) else identity(scene)
    if sid is None:
        return
    if volume_id is None:
        _scenes.pop(sid, None)
    elif sid in _scenes:
        _scenes[sid].volumes.pop(volume_id, None)


def scenes_setup_besides(scene):
    """Other scenes of the file that are set up (Remove must leave their datablocks alone)."""
    return [s for s in bpy.data.scenes if s != scene and getattr(s, "rayvolume", None) is not None
            and s.rayvolume.is_setup]
