"""Names and tags of everything the add-on creates, so remove() finds exactly its own."""
import hashlib

PREFIX = "RV_"
# Custom property on our datablocks / nodes (value: format version).  Not "rayvolume": before
# Blender 5.0 the registered Object.rayvolume settings live in the same ID-property dictionary,
# so every object would look like ours.
TAG = "rayvolume_owned"
WRAP_KEY = "rayvolume_wrap"  # custom property on a user material we wrapped: how to restore it
USER_OUTPUT_KEY = "rayvolume_user_output"  # on the user's Material Output we retargeted: found again whatever its name
SOURCE_KEY = "rayvolume_source"  # on our hull object: name of the Volume object it stands for
MEMBERS_KEY = "rayvolume_members"  # on a joint hull: JSON list of its overlap group's volume ids
ID_KEY = "rayvolume_id"        # on a Volume object and a scene: its stable identity (state.py)
SCENE_KEY = "rayvolume_scene"  # on our datablocks: the id of the scene they belong to
VOLUME_KEY = "rayvolume_volume"  # on a volume's datablocks: the id of the volume they stand for
KIND_KEY = "rayvolume_kind"    # on a volume's datablocks: which part ("hull", "atlas", "sampler"...)
COLLECTION = PREFIX + "rayvolume"
COMPOSITE_TRANSPARENCY = "Transparency"  # composite group output: the transparency to add back (wrap_materials)

NODE_VERSION = 8             # bump when the generated node trees change shape


def tagged(idblock):
    return idblock.get(TAG) is not None


def tag(idblock, version=NODE_VERSION):
    idblock[TAG] = version
    return idblock


def mark_part(idblock, scene_id, volume_id, kind):
    idblock[SCENE_KEY] = scene_id
    if volume_id is not None:
        idblock[VOLUME_KEY] = volume_id
    idblock[KIND_KEY] = kind
    return idblock


def is_part(idblock, scene_id, volume_id, kind):
    return (idblock.get(TAG) is not None and idblock.get(SCENE_KEY) == scene_id
            and idblock.get(VOLUME_KEY) == volume_id and idblock.get(KIND_KEY) == kind)


def per_volume(kind, volume_object_name):
    """The name a volume's part gets when it is made (found later by its ids, state.part)."""
    return f"{PREFIX}{kind}_{volume_object_name}"


MESH_MAP_PREFIX = "rv_ix_"


def mesh_map_keys(volume_id):
    """Custom property names (rows 0-2, offset) of a mesh's object -> index map for one volume
    (mesh_index.py), from the volume's id (a rename keeps them); a hash keeps them plain names."""
    h = hashlib.md5(volume_id.encode("utf-8")).hexdigest()[:10]
    return tuple(f"{MESH_MAP_PREFIX}{h}_{s}" for s in ("r0", "r1", "r2", "off"))

