"""Builders for the sample scenes: procedural fields (numpy), .vdb writing, bpy scene parts, scenes."""
