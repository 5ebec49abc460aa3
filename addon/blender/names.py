"""Names and tags of everything the add-on creates, so remove() finds exactly its own."""
PREFIX = "RV_"
# Custom property on our datablocks / nodes (value: format version).  Not "rayvolume": before
# Blender 5.0 the registered Object.rayvolume settings live in the same ID-property dictionary,
# so every object would look like ours.
TAG = "rayvolume_owned"
WRAP_KEY = "rayvolume_wrap"  # custom property on a user material we wrapped: how to restore it
SOURCE_KEY = "rayvolume_source"  # on our hull object: name of the Volume object it stands for
MEMBERS_KEY = "rayvolume_members"  # on a joint hull: JSON list of its overlap group's volumes
COLLECTION = PREFIX + "rayvolume"

NODE_VERSION = 6             # bump when the generated node trees change shape


def tagged(idblock):
    return idblock.get(TAG) is not None


def tag(idblock, version=NODE_VERSION):
    idblock[TAG] = version
    return idblock


def per_volume(kind, volume_object_name):
    return f"{PREFIX}{kind}_{volume_object_name}"
