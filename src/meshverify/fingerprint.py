"""What computed a result: a fingerprint of the code and of the numerical libraries.

``code_fingerprint()`` hashes the source of every module of the installed ``meshverify`` and
``fem_reference`` packages that can change a run's numbers (sha256 over sorted (relative path,
bytes) pairs; 16 hex digits; the report renderer, the command line, the Python API front end
(``api.py`` and the package ``__init__.py`` that re-exports it) and the suite drivers, which
read or launch runs but compute none of their numbers, are left out: ``_NOT_RUN``) and
records the versions of the numerical dependencies and, where the source is a git work tree, the
commit and whether it has uncommitted changes (informational: the hash is what counts, so an
edit that was never committed still changes it). A cached run is reused only when its record
carries the current fingerprint, and ``meshverify report --check DIR`` lists the runs of a study
folder that do not (stale), so a report can prove it is current for the installed code.
"""

from __future__ import annotations

import hashlib
import subprocess
from functools import lru_cache
from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

__all__ = ["code_fingerprint", "fingerprint_key", "DEPENDENCIES"]

#: the libraries whose numbers can change a result
DEPENDENCIES = ("numpy", "scipy", "scikit-fem", "numba", "meshio", "sympy", "pyamg", "shapely", "cvxopt", "pypardiso")
_PACKAGES = ("meshverify", "fem_reference")


#: paths (relative to the meshverify package) that never compute a run's numbers
_NOT_RUN = ("report/", "stability/", "cli.py", "__main__.py", "bench.py", "api.py", "__init__.py", "testing.py",
            "json_schema.py", "feedback.py")


def _source_hash() -> str:
    h = hashlib.sha256()
    for name in _PACKAGES:
        try:
            root = Path(import_module(name).__file__).parent
        except ImportError:
            continue
        for path in sorted(root.rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            if name == "meshverify" and rel.startswith(_NOT_RUN):
                continue
            h.update(f"{name}/{path.relative_to(root).as_posix()}\0".encode())
            h.update(path.read_bytes())
            h.update(b"\0")
    return h.hexdigest()[:16]


def _git(root: Path) -> dict[str, Any] | None:
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", ".", "../../fem_reference"],
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": bool(dirty)}


@lru_cache(maxsize=1)
def code_fingerprint() -> dict[str, Any]:
    """{"code": source hash, "dependencies": {name: version}, "git": {commit, dirty} or None, "key"}."""
    deps = {}
    for dep in DEPENDENCIES:
        try:
            deps[dep] = version(dep)
        except PackageNotFoundError:
            continue
    import meshverify

    out = {"code": _source_hash(), "dependencies": deps,
           "git": _git(Path(meshverify.__file__).resolve().parent)}
    blob = f"{out['code']}|" + "|".join(f"{k}={v}" for k, v in sorted(deps.items()))
    out["key"] = hashlib.sha256(blob.encode()).hexdigest()[:16]
    return out


def fingerprint_key() -> str:
    """The short key of the code and dependency versions (what a cached record must match)."""
    return code_fingerprint()["key"]
