"""numba for adpkit's compiled paths: one decorator, ``prange``, and a guard for the cache.

numba is a core dependency; without it (an environment that removed it) :func:`njit` is the
identity, :data:`prange` is ``range`` and the compiled modules stay plain Python.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

try:
    import numba
except ImportError:  # pragma: no cover - numba is a core dependency
    numba = None  # type: ignore[assignment]

from adpkit.errors import missing_dependency

__all__ = ["drop_stale_cache", "njit", "numba", "prange", "require_numba"]

prange = range if numba is None else numba.prange


def njit(**flags: Any) -> Callable[[Callable[..., Any]], Any]:
    """``numba.njit(cache=True, fastmath=False, **flags)``, or the identity without numba."""
    if numba is None:  # pragma: no cover
        return lambda fun: fun
    return numba.njit(cache=True, fastmath=False, **flags)  # type: ignore[no-any-return]


def require_numba() -> None:
    """MissingDependencyError naming the ``fast`` extra when numba is not installed (a backend
    "numba" asked for explicitly)."""
    if numba is None:
        raise missing_dependency("numba", "fast")


def drop_stale_cache(dispatcher: Any, *dependencies: str | Path) -> None:
    """Remove the numba cache of ``dispatcher``'s module when a file it compiles in changed.

    numba keys a cache entry on the content of the function's own source file only, so an
    entry outlives an edit (or an upgrade) of a callee defined in another file. A stamp
    beside the cache holds the hash of the ``dependencies`` (source files) the cache was built
    with; on a mismatch the module's entries are deleted (compiled afresh at the first call)
    and the stamp is renewed. Call it at import time, after the functions are defined. Best
    effort: a cache that cannot be read or written is left to numba.
    """
    cache = getattr(dispatcher, "_cache", None)
    folder = getattr(cache, "_cache_path", None)
    module = getattr(getattr(dispatcher, "py_func", None), "__module__", None)
    if folder is None or module is None:
        return
    digest = hashlib.sha256()
    for path in dependencies:
        digest.update(Path(path).read_bytes())
    stamp = Path(folder) / f"{module.rsplit('.', 1)[-1]}.deps"
    try:
        if stamp.is_file() and stamp.read_text() == digest.hexdigest():
            return
        for entry in Path(folder).glob(f"{stamp.stem}.*.nb[ic]"):
            entry.unlink(missing_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        pass
