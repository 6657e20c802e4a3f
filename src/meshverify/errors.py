"""Errors that meshverify reports to users as one clear line, never as a traceback."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = ["MeshverifyError", "SceneError", "SolveError", "NotMeasurableError"]


class MeshverifyError(Exception):
    """Base class of every error that the command line prints as a message (exit code 2)."""


def _fmt_allowed(allowed: Any) -> str:
    if isinstance(allowed, str):
        return allowed
    if isinstance(allowed, Iterable):
        items = [repr(a) if isinstance(a, str) else str(a) for a in allowed]
        return ", ".join(items) if items else "(none)"
    return str(allowed)


class SceneError(MeshverifyError):
    """A bad scene (or study) entry: names the key, the bad value and what is allowed.

    >>> str(SceneError("method.integration", "scnii", ["gauss", "dni", "scni"]))
    "method.integration = 'scnii' is not allowed; allowed: 'gauss', 'dni', 'scni'"
    """

    def __init__(self, key: str, value: Any, allowed: Any, problem: str | None = None):
        self.key = key
        self.value = value
        self.allowed = allowed
        what = problem or "is not allowed"
        shown = "(missing)" if value is _MISSING else repr(value)
        if len(shown) > _SHOWN:  # a 200 KB expression is named, not echoed
            shown = f"{shown[:_SHOWN - 40]}... ({len(shown)} characters)"
        super().__init__(f"{key} = {shown} {what}; allowed: {_fmt_allowed(allowed)}")
        self._args = (key, value, allowed, problem)

    def __reduce__(self):
        # picklable, so an input error raised in a worker process reaches the parent as itself
        # (a pool whose result thread cannot unpickle an exception hangs)
        return (type(self), self._args)


_SHOWN = 160


class _Missing:
    def __repr__(self) -> str:
        return "(missing)"


_MISSING = _Missing()
SceneError.MISSING = _MISSING  # type: ignore[attr-defined]


class SolveError(MeshverifyError):
    """A run that cannot go on (singular system, diverging run): the message is the diagnosis."""


class NotMeasurableError(MeshverifyError):
    """A quantity of interest that this run cannot measure (a period in a run shorter than one, a
    crack angle without a crack): the record keeps it with ``value = null`` and this reason, so the
    gap is stated, never a silent NaN."""
