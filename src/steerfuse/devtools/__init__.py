"""Tools for working on steerfuse itself (not used by the pipeline or the car)."""
