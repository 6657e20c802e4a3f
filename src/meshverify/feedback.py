"""Feedback on long work: the one progress-bar rule and the package logger.

``progress_bar(total, desc)`` is a tqdm bar on stderr when it helps: by default only when stderr is
a terminal (and ``total`` reaches ``min_total``), always with ``MESHVERIFY_PROGRESS=1`` (the command
line's ``--progress``, for batch logs: the bar then refreshes at most every 10 s), never with
``MESHVERIFY_PROGRESS=0`` (``-q``) or ``quiet=True``. ``log`` is the ``meshverify`` logger: a run
logs one INFO line per phase with its time (``meshverify -v``).
"""

from __future__ import annotations

import logging
import os
import sys

__all__ = ["log", "progress_bar", "progress_forced"]

log = logging.getLogger("meshverify")


class _NoBar:
    n = 0

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix_str(self, text: str, refresh: bool = True) -> None: ...

    def close(self) -> None: ...


def progress_forced() -> bool | None:
    """True (``MESHVERIFY_PROGRESS=1``), False (``=0``) or None (decide by the terminal)."""
    value = os.environ.get("MESHVERIFY_PROGRESS", "").strip()
    return {"1": True, "0": False}.get(value)


def progress_bar(total: int, desc: str, unit: str = "it", quiet: bool = False, min_total: int = 0,
                 leave: bool = True, initial: int = 0):
    """A tqdm bar on stderr, or an object with the same ``update``/``close`` that shows nothing."""
    forced = progress_forced()
    show = forced if forced is not None else (sys.stderr.isatty() and total >= min_total)
    if quiet or not show:
        bar = _NoBar()
        bar.n = initial
        return bar
    from tqdm import tqdm

    tty = sys.stderr.isatty()
    return tqdm(total=total, initial=initial, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=tty,
                mininterval=0.5 if tty else 10.0, leave=leave)
