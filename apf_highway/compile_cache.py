"""numba's on-disk cache, kept in step with the package's sources.

numba caches each compiled function next to its source file (`__pycache__/*.nbi`, `*.nbc`) and
checks only that file's time stamp: a compiled function that calls functions of another module
(the controller's step calls `fields`, `lane_selection`, `road_terms` and `scene`) keeps their
old code after they are edited (numba issue #1833). Running stale machine code gives wrong
results or corrupts memory. So the package stamps its cache with a hash of all its sources and
discards the cache when the hash differs; the next run compiles afresh (about 13 s).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

STAMP_NAME = "numba-sources.sha256"


def sources_digest(package_dir: Path) -> str:
    """SHA-256 of the names and contents of the package's `.py` files."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def discard_if_stale(package_dir: Path) -> bool:
    """Delete the package's numba cache files unless their stamp matches the sources; write the
    stamp. Returns True when files were discarded. A cache directory that cannot be written
    (a read-only install) is left alone: its sources do not change."""
    cache_dir = package_dir / "__pycache__"
    stamp = cache_dir / STAMP_NAME
    digest = sources_digest(package_dir)
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        cache_dir.mkdir(exist_ok=True)
        stale = [p for pattern in ("*.nbi", "*.nbc") for p in cache_dir.glob(pattern)]
        for path in stale:
            path.unlink(missing_ok=True)
        tmp = cache_dir / f"{STAMP_NAME}.tmp"
        tmp.write_text(digest)
        tmp.replace(stamp)
    except OSError:
        return False
    return bool(stale)
