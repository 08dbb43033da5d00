"""APF highway driving with relative-velocity ellipses (see README.md)."""

from pathlib import Path

from apf_highway.compile_cache import discard_if_stale

# Before any compiled module is imported: numba would otherwise reuse stale machine code of an
# edited module inside another module's cache (see compile_cache).
discard_if_stale(Path(__file__).parent)
