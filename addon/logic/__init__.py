"""Pure logic of the add-on: scene description -> arrays, atlas layout, camera maths.

Nothing in this package imports bpy, so it is testable with plain CPython and numpy.
"""
