"""Names and tags of everything the add-on creates, so remove() finds exactly its own."""
PREFIX = "RV_"
TAG = "rayvolume"            # custom property on our datablocks / nodes: value = format version
WRAP_KEY = "rayvolume_wrap"  # custom property on a user material we wrapped: how to restore it
SOURCE_KEY = "rayvolume_source"  # on our hull object: name of the Volume object it stands for
COLLECTION = PREFIX + "rayvolume"

NODE_VERSION = 5             # bump when the generated node trees change shape


def tagged(idblock):
    return idblock.get(TAG) is not None


def tag(idblock, version=NODE_VERSION):
    idblock[TAG] = version
    return idblock


def per_volume(kind, volume_object_name):
    return f"{PREFIX}{kind}_{volume_object_name}"
