"""Progress reporting for long runs: tqdm when installed and enabled, else silent."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")


def progress(iterable: Iterable[T], total: int | None = None, desc: str = "",
             enabled: bool | None = None) -> Iterator[T]:
    """Wrap ``iterable`` in a tqdm bar on stderr.

    Enabled when ``enabled`` is True, or (``None``) when stderr is a terminal and the
    environment variable ``ADPKIT_PROGRESS`` is not ``0``.
    """
    if enabled is None:
        enabled = sys.stderr.isatty() and os.environ.get("ADPKIT_PROGRESS", "1") != "0"
    if enabled:
        try:
            from tqdm import tqdm
        except ImportError:
            pass
        else:
            yield from tqdm(iterable, total=total, desc=desc, leave=False, file=sys.stderr)
            return
    yield from iterable
