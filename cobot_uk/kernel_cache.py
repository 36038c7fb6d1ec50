"""Numba's on-disk cache of the compiled kernels, kept in step with the source.

Numba keys each cached kernel by the timestamp of the file that defines it, but a kernel that
calls one from another file (the closed loop's ``_actuate`` calls the friction model's) keeps
the callee it was compiled with: after an edit of ``friction.py`` alone it would run the old
friction law. :func:`check` stamps the cache with a hash of the package's source and empties
it where the hash changed (next to the source, and under ``NUMBA_CACHE_DIR`` where that is
set), so the next call compiles afresh (a few seconds, once). It runs when the package is
imported.

Limits: a process that imported the package before an edit and compiles a kernel after it
writes that kernel from the old source, under the new stamp (restart long-lived processes,
or delete the cache, after editing the source); an installed copy whose folder is read-only
leaves numba its own user-wide cache, which this does not reach.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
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


def _cache_folders(root: Path) -> list[Path]:
    """Where numba keeps this package's kernels: next to the source, and under
    ``NUMBA_CACHE_DIR`` where that is set (one folder per source folder, named by numba)."""
    folders = [root]
    custom = os.environ.get("NUMBA_CACHE_DIR")
    if custom:
        from numba.core.caching import _CacheLocator  # numba's own naming of those folders

        for source in {p.parent for p in root.rglob("*.py")}:
            name = _CacheLocator.get_suitable_cache_subpath(str(source / "x.py"))
            if (Path(custom) / name).is_dir():
                folders.append(Path(custom) / name)
    return folders


def check(root: Path = ROOT, stamp: Path = STAMP) -> bool:
    """Empty the kernel cache under ``root`` if the source changed since it was stamped;
    True where it was emptied."""
    digest = source_hash(root)
    with contextlib.suppress(OSError):
        if stamp.read_text() == digest:
            return False
    for folder in _cache_folders(root):
        for pattern in ("*.nbi", "*.nbc"):
            for path in folder.rglob(pattern):
                with contextlib.suppress(OSError):
                    path.unlink()
    with contextlib.suppress(OSError):
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    return True
