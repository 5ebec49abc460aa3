"""Per-frame builds: grid reading, the per-volume ray-volume, the overlap methods, lights and shadows."""
