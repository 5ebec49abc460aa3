"""Per-light settings: light.rayvolume (PropertyGroup on the Light datablock)."""
import bpy
from bpy.props import BoolProperty, PointerProperty


def _tag(self, context):
    # A registered property's change does not by itself reach the depsgraph handler: tag the
    # light so the inputs hash of every lit volume sees it.
    self.id_data.update_tag()


class RV_PG_light_settings(bpy.types.PropertyGroup):
    """How a light acts on the ray-volumes"""
    use_scattering: BoolProperty(name="Lights Ray-Volumes", default=True, update=_tag,
                                 description="This light scatters in the ray-volumes (one transmittance "
                                             "build per lit volume, reused while neither moves)")
    use_volume_shadow: BoolProperty(name="Volume Shadows on Meshes", default=True, update=_tag,
                                    description="A sun: meshes under a ray-volume get its transmittance "
                                                "(the strongest such sun only)")


CLASSES = (RV_PG_light_settings,)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Light.rayvolume = PointerProperty(type=RV_PG_light_settings)


def unregister():
    del bpy.types.Light.rayvolume
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
