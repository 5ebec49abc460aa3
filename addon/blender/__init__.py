"""The Blender layer: everything that touches bpy. Pure maths lives in ../logic."""
