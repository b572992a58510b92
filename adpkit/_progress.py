"""Progress reporting for long runs: tqdm when installed and enabled, else silent.

``ADPKIT_PROGRESS``: ``0`` turns bars off, ``1`` turns them on even off a terminal; unset, bars
show when stderr is a terminal or the code runs in a Jupyter kernel. ``tqdm.auto`` picks the
notebook widget in Jupyter and the text bar elsewhere.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")


def progress_enabled() -> bool:
    """Whether bars show by default (module docstring)."""
    setting = os.environ.get("ADPKIT_PROGRESS", "").strip()
    if setting in ("0", "1"):
        return setting == "1"
    return sys.stderr.isatty() or "ipykernel" in sys.modules


def progress(iterable: Iterable[T], total: int | None = None, desc: str = "",
             enabled: bool | None = None) -> Iterator[T]:
    """Wrap ``iterable`` in a tqdm bar (``tqdm.auto``: a widget in notebooks, text on stderr
    elsewhere) when ``enabled``, or (``None``) when :func:`progress_enabled`."""
    if enabled is None:
        enabled = progress_enabled()
    if enabled:
        try:
            from tqdm.auto import tqdm
        except ImportError:
            pass
        else:
            yield from tqdm(iterable, total=total, desc=desc, leave=False, file=sys.stderr)
            return
    yield from iterable
