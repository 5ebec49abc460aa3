"""The three ways a group of overlapping volumes is drawn (Overlapping Volumes), as peers behind
one small interface that Set Up and the per-frame refresh loop over (docs/overlap.md):

- SEPARATE: every volume its own ray-volume (a group is always one volume);
- JOINT: the group's media resampled into one grid, one ray-volume (joint_volumes.py);
- SLICES: the host (the largest) keeps its own ray-volume, the guests are translucent slices in it
  (volume_slices.py).

A group is a list of Volume objects, its anchor first: the anchor's hull, atlas and composite
stand for the whole group. What a hull stands for is recorded on it (mark()); group_of() reads it
back, by the volumes' ids, so a refresh needs no setting and survives renames. Removing a group's
parts is the same for all three (everything carrying the volumes' ids, scene_setup._remove_volume).
"""
from . import joint_volumes, volume_slices, volume_update


class Separate:
    key = "SEPARATE"
    bakeable = True     # the per-frame state is all in images and node values (bake.py)

    def mark(self, hull, group):
        joint_volumes.mark_hull(hull, group[:1])
        volume_slices.mark_guests(hull, [])

    def make(self, scene, group, sampler, collection):
        """The datablocks beyond the anchor's atlas, sampler, composite and hull (Set Up only)."""

    def build(self, scene, depsgraph, group, hull, image, sampler, force=False, errors=None):
        """Rebuild what changed. -> [stats] (None for a part unchanged). An exception of the anchor
        is raised; of a slices guest, appended to `errors` (a list, given by a refresh), else raised."""
        return [volume_update.update(scene, depsgraph, group[0], hull, image, sampler, force=force)]


class Joint(Separate):
    key = "JOINT"

    def mark(self, hull, group):
        joint_volumes.mark_hull(hull, group)
        volume_slices.mark_guests(hull, [])

    def build(self, scene, depsgraph, group, hull, image, sampler, force=False, errors=None):
        if len(group) < 2:
            return super().build(scene, depsgraph, group, hull, image, sampler, force, errors)
        return [joint_volumes.update(scene, depsgraph, group, hull, image, sampler, force=force)]


class Slices(Separate):
    key = "SLICES"
    bakeable = False    # the slices follow the camera every frame (bake.py sets the group up as JOINT)

    def mark(self, hull, group):
        joint_volumes.mark_hull(hull, group[:1])
        volume_slices.mark_guests(hull, group[1:])

    def make(self, scene, group, sampler, collection):
        for guest in group[1:]:
            volume_slices.setup(scene, group[0], guest, sampler, collection)

    def build(self, scene, depsgraph, group, hull, image, sampler, force=False, errors=None):
        out = super().build(scene, depsgraph, group, hull, image, sampler, force, errors)
        for guest in group[1:]:         # after the host: they read its last build
            try:
                out.append(volume_slices.update(scene, depsgraph, group[0], guest, force=force))
            except Exception as e:  # noqa: BLE001 (one guest's problem: the host and the others carry on)
                if errors is None:
                    raise
                errors.append(e)
        return out


METHODS = {m.key: m for m in (Separate(), Joint(), Slices())}


def chosen(scene):
    """The method the scene's setting asks for (Set Up)."""
    return METHODS[scene.rayvolume.overlap_method]


def plan(scene, depsgraph, volumes):
    """-> the groups of the chosen method, anchor first (joint_volumes.plan)."""
    return joint_volumes.plan(scene, depsgraph, volumes)


def group_of(scene, hull, anchor, by_id=None):
    """-> (method, group, gone): what a hull stands for, read from what mark() recorded (the
    members still in the scene), and how many members left the scene since."""
    members = joint_volumes.members_of(scene, hull, by_id)
    if members is not None:
        return METHODS["JOINT"], members, len(joint_volumes.member_ids(hull)) - len(members)
    if volume_slices.guest_ids(hull):
        guests = volume_slices.guests_of(scene, hull, by_id)
        return METHODS["SLICES"], [anchor] + guests, len(volume_slices.guest_ids(hull)) - len(guests)
    return METHODS["SEPARATE"], [anchor], 0
