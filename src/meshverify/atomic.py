"""Atomic output: every file meshverify writes appears whole or not at all.

``atomic_path(path)`` yields a temporary name in the destination folder; when the block ends
without error the file is given the mode the user's umask allows (not mkstemp's 0600, so a
colleague can open it) and renamed onto ``path`` (``os.replace``, atomic on POSIX); on error the
temporary file is removed and ``path`` is untouched.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["atomic_path", "write_json_atomic", "json_default", "strict"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """A temporary path beside ``path`` (ending in ``suffix``, default ``path``'s own suffix so
    writers that choose a format by extension work); renamed onto ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=suffix or path.suffix or ".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def json_default(o: Any) -> Any:
    """JSON for numpy arrays and scalars, tuples and sets; anything else as its str."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, tuple | set | frozenset):
        return list(o)
    return str(o)


def strict(data: Any) -> Any:
    """``data`` with every non-finite float (NaN, inf) replaced by None, so the JSON is strict (no
    NaN tokens, which strict parsers reject); numpy values are made plain first."""
    if isinstance(data, dict):
        return {k: strict(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return [strict(v) for v in data]
    if isinstance(data, np.ndarray):
        return strict(data.tolist())
    if isinstance(data, np.generic):
        data = data.item()
    if isinstance(data, float) and not math.isfinite(data):
        return None
    return data


def write_json_atomic(path: str | Path, data: Any) -> None:
    """Write ``data`` as indented strict JSON to ``path`` (non-finite numbers as null), atomically
    and fsynced."""
    with atomic_path(path, ".tmp") as tmp, open(tmp, "w") as fh:
        json.dump(strict(data), fh, indent=2, default=json_default, allow_nan=False)
        fh.flush()
        os.fsync(fh.fileno())
