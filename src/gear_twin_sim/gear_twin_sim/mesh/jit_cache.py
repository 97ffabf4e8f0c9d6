"""Drop numba's on-disk caches of the simulator when any of its jitted sources changed.

numba's `cache=True` keys a cached function on its own file's modification time and size
only. A compiled caller embeds its jitted callees, so when `pits.py` changes, the cached
`kernels.cells_kernel` (and `mesh_coupling._fill_history`, which embeds that) silently keep
the old callee code: a slower or different physics than the source shows. This module keeps
one fingerprint of every source file of `mesh/` and `dynamics/` next to their caches and,
when it differs, removes the cache files of both packages so numba recompiles them.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_PACKAGE_DIRS = ('mesh', 'dynamics')
_STAMP_NAME = 'jit_sources.sha256'


def source_fingerprint(root: Path) -> str:
    """Return the SHA-256 of every .py file of the jitted packages under ``root`` (sorted)."""
    digest = hashlib.sha256()
    for name in _PACKAGE_DIRS:
        for path in sorted((root / name).glob('*.py')):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def invalidate_stale_caches(root: Path | None = None) -> bool:
    """Remove the packages' numba cache files if the sources changed since they were written.

    Args:
        root: the gear_twin_sim package directory (None: this installation's).

    Returns:
        True when caches were removed (the next call of each kernel recompiles it).
    """
    root = Path(__file__).resolve().parent.parent if root is None else root
    stamp = root / 'mesh' / '__pycache__' / _STAMP_NAME
    fingerprint = source_fingerprint(root)
    try:
        if stamp.read_text() == fingerprint:
            return False
    except OSError:
        pass
    try:
        for name in _PACKAGE_DIRS:
            cache = root / name / '__pycache__'
            for pattern in ('*.nbi', '*.nbc'):
                for path in cache.glob(pattern):
                    path.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(fingerprint)
    except OSError:
        return False  # read-only installation: numba caches elsewhere, nothing to guard here
    return True
