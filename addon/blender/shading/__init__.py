"""Generated node trees: atlas lookups, composites, wrapped user materials, surface translucency."""
