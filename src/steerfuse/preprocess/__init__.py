"""Pure-numpy preprocessing shared by extraction and the car's runtime (no torch)."""
