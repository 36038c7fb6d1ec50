"""Numba's on-disk cache of the compiled kernels, kept in step with the source.

Numba keys each cached kernel by the timestamp of the file that defines it, but a kernel that
calls one from another file (the closed loop's ``_actuate`` calls the friction model's) keeps
the callee it was compiled with: after an edit of ``friction.py`` alone it would run the old
friction law. :func:`check` stamps the cache with a hash of the package's source and empties
it where the hash changed, so the next call compiles afresh (a few seconds, once). It runs
when the package is imported; an installed copy whose folder is read-only leaves numba its
own fallback cache (a new version there is a new folder, so nothing stale survives).
"""

from __future__ import annotations

import contextlib
import hashlib
from pathlib import Path

ROOT = Path(__file__).resolve().parent
STAMP = ROOT / "__pycache__" / "kernels.stamp"


def source_hash(root: Path = ROOT) -> str:
    """A hash of every Python file of the package (its path and its bytes)."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def check(root: Path = ROOT, stamp: Path = STAMP) -> bool:
    """Empty the kernel cache under ``root`` if the source changed since it was stamped;
    True where it was emptied."""
    digest = source_hash(root)
    with contextlib.suppress(OSError):
        if stamp.read_text() == digest:
            return False
    for pattern in ("*.nbi", "*.nbc"):
        for path in root.rglob(pattern):
            with contextlib.suppress(OSError):
                path.unlink()
    with contextlib.suppress(OSError):
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    return True
