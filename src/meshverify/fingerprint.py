"""What computed a result: the modules that computed it and the versions of the numerical libraries.

A run's numbers come from a few modules and what they import: the runner (``meshverify.run``: nodes,
norms, the loader, the scene, ...), the method's solve module, the problem's module, the integration
scheme and the peridynamic model the method's options name, and the module of each declared effect
(``entry_modules``). ``code_fingerprint(scene)`` hashes exactly those files: the static import
closure of the entry modules (``import_closure``), sha256 over the sorted (package/relative path,
sha256 of the bytes) pairs of its files, 16 hex digits (``code``; ``modules`` is how many files), and
sha256 of that with the versions of the numerical dependencies (``key``, what a cached record must
match). So an edit to ``rk/explicit.py`` makes RKPM runs stale and no other, an edit to a problem's
module only the runs of that problem and of the modules that import it (``problems/__init__.py``
imports ``poisson_sine`` itself, so every run counts it; ``rk/explicit.py`` and ``fem_reference``
import ``problems/taylor_bar.py``), and a new module that nothing imports none at all. Without a
scene, ``code_fingerprint()`` is the fingerprint of the runner's modules alone, the part every run
shares. The hard-case suite hashes its judges the same way, in their own scope (``SCOPES["judge"]``,
``stability.suite.judge_source``).

The closure is read from the source, not from an import: every ``import meshverify.x``, ``from .x
import y`` and ``from ..x import y`` (``y`` taken as the submodule ``x.y`` where there is one), at
module level or inside a function, with the ``__init__.py`` of every package an import executes.
Left out, and not followed:

- imports under ``if TYPE_CHECKING:``: annotations only, they execute nothing;
- ``import_module("...")`` and ``__import__`` calls: the registries load their built-in variants by
  name that way, and following them would put every scheme, problem and method into every closure;
  the entry modules add the variant a scene uses;
- ``_NOT_RUN``: modules that read or launch runs but compute none of their numbers (the report
  renderer, the command line, the Python API and the package ``__init__`` that re-exports it, the
  suite drivers, the hard-case suite, this module).

Only files of ``meshverify`` and ``fem_reference`` are hashed (``fem_reference``, registered through
an entry point, is the fem method's solve module and so in the closure of FEM runs); other libraries
count by their versions, and a method registered from another package by nothing of its own. A
record also carries ``git`` (commit, uncommitted changes; informational: the hash is what counts, so
an edit never committed still changes it). Closures are cached per set of entry modules and file
digests per path, for the life of the process.
"""

from __future__ import annotations

import ast
import hashlib
import subprocess
from collections.abc import Callable, Iterable, Sequence
from functools import cache, lru_cache
from importlib.metadata import PackageNotFoundError, version
from importlib.util import find_spec
from pathlib import Path
from typing import Any

__all__ = ["code_fingerprint", "entry_modules", "import_closure", "source_hash", "key_of", "dependencies",
           "difference", "DEPENDENCIES", "RUNNER", "SCOPES"]

#: the libraries whose numbers can change a result
DEPENDENCIES = ("numpy", "scipy", "scikit-fem", "numba", "meshio", "sympy", "pyamg", "shapely", "cvxopt", "pypardiso")
#: the packages whose source is hashed
_PACKAGES = ("meshverify", "fem_reference")

#: paths (relative to the meshverify package) that never compute a run's numbers
_NOT_RUN = ("report/", "stability/", "cli.py", "__main__.py", "bench.py", "api.py", "__init__.py", "testing.py",
            "json_schema.py", "feedback.py", "fingerprint.py")

#: the entry modules of each kind of run besides the scene's own: a run is the runner's; a patch run is a
#: run scored by ``patch.score_patch``; a modes analysis is ``modes.analyse_modes``, which solves nothing
RUNNER = {"run": ("meshverify.run",), "patch": ("meshverify.run", "meshverify.patch"), "modes": ("meshverify.modes",)}


def _run_scope(path: str) -> bool:
    return not (path.startswith("meshverify/") and path[len("meshverify/"):].startswith(_NOT_RUN))


#: which files a closure may hold ("package/relative path" -> bool); a file outside is neither hashed
#: nor followed. "run": every computing module; "judge": the hard-case suite's own modules (its cases,
#: registry, verdicts and suite; what they read of the runs is covered by the runs' fingerprints)
SCOPES: dict[str, Callable[[str], bool]] = {
    "run": _run_scope,
    "judge": lambda p: p.startswith("meshverify/stability/") and p not in ("meshverify/stability/report.py",
                                                                        "meshverify/stability/cli.py"),
}


@lru_cache(maxsize=1)
def installed_roots() -> tuple[Path, ...]:
    """The folders that hold the installed ``meshverify`` and ``fem_reference`` packages."""
    roots = []
    for name in _PACKAGES:
        spec = find_spec(name)
        if spec is not None and spec.submodule_search_locations:
            roots.append(Path(next(iter(spec.submodule_search_locations))).resolve().parent)
    return tuple(dict.fromkeys(roots))


@cache
def _module_file(name: str, roots: tuple[Path, ...]) -> tuple[str, Path] | None:
    """("package/relative path", file) of the module ``name`` under ``roots``, or None (not ours)."""
    top, *rest = name.split(".")
    if top not in _PACKAGES:
        return None
    for root in roots:
        base = root / top
        if (base / "__init__.py").is_file():
            break
    else:
        return None
    stem = base.joinpath(*rest)
    for path in (stem / "__init__.py", stem.parent / f"{stem.name}.py") if rest else (base / "__init__.py",):
        if path.is_file():
            return f"{top}/{path.relative_to(base).as_posix()}", path
    return None


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


#: the fields of a statement that hold statements (``handlers``: except clauses, ``cases``: match cases)
_BLOCKS = ("body", "orelse", "finalbody", "handlers", "cases")


@cache
def _imports(path: Path, name: str) -> tuple[str, ...]:
    """The module names the file of module ``name`` imports (absolute; ``from a import b`` gives
    ``a`` and ``a.b``, the second kept by the caller only when it is a module), TYPE_CHECKING
    blocks left out."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: list[str] = []
    stack: list[ast.AST] = [ast.parse(path.read_bytes(), str(path))]
    while stack:  # statements only (an import is one): the bodies of modules, functions, classes, blocks
        node = stack.pop()
        if isinstance(node, ast.Import):
            found += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            found.append(base)
            found += [f"{base}.{alias.name}" for alias in node.names if alias.name != "*"]
        elif isinstance(node, ast.If) and _is_type_checking(node.test):
            stack += node.orelse
        else:
            for block in _BLOCKS:
                stack += getattr(node, block, ())
    return tuple(dict.fromkeys(found))


@cache
def _closure(entries: frozenset[str], roots: tuple[Path, ...], scope: str) -> tuple[tuple[str, Path], ...]:
    keep = SCOPES[scope]
    files: dict[str, Path] = {}
    seen: set[str] = set()
    todo = sorted(entries)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        found = _module_file(name, roots)
        if found is None or not keep(found[0]):
            continue
        files[found[0]] = found[1]
        parts = name.split(".")
        todo += [".".join(parts[:i]) for i in range(1, len(parts))]  # the packages the import executes
        todo += _imports(found[1], name)
    return tuple(sorted(files.items()))


def import_closure(entries: Iterable[str], roots: Sequence[Path] | None = None, scope: str = "run") -> list[str]:
    """The files ("package/relative path", sorted) of the static import closure of the modules
    ``entries`` under ``roots`` (folders holding the packages; default the installed ones), limited
    to ``SCOPES[scope]``."""
    return [rel for rel, _ in _closure(frozenset(entries), tuple(roots or installed_roots()), scope)]


@cache
def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@cache
def _source(entries: frozenset[str], roots: tuple[Path, ...], scope: str) -> tuple[str, int]:
    files = _closure(entries, roots, scope)
    h = hashlib.sha256()
    for rel, path in files:
        h.update(f"{rel}\0{_digest(path)}\0".encode())
    return h.hexdigest()[:16], len(files)


def source_hash(entries: Iterable[str], roots: Sequence[Path] | None = None, scope: str = "run") -> tuple[str, int]:
    """(16 hex digits of sha256 over the sorted (package/relative path, sha256 of the bytes) pairs of
    ``import_closure(entries, roots, scope)``, the number of files)."""
    return _source(frozenset(entries), tuple(roots or installed_roots()), scope)


def entry_modules(scene: Any = None, kind: str = "run") -> frozenset[str]:
    """The modules where a run of ``scene`` (a Scene or its dict; validated or not: names that are not
    registered are skipped) starts computing: ``RUNNER[kind]``, the method's solve module, the
    problem class's module, the integration scheme's and the peridynamic model's module when the
    method's options name one, and each declared effect's class module. Known from the scene alone,
    so a cached record can be checked without running it."""
    mods = set(RUNNER[kind])
    if scene is None:
        return frozenset(mods)
    from .errors import SceneError

    d = scene if isinstance(scene, dict) else scene.to_dict()
    method = d.get("method") or {}
    try:
        from .methods import get_method

        mods.add(get_method(method.get("name")).solve.__module__)
    except SceneError:
        pass
    try:
        from .problems import get_problem_class

        mods.add(get_problem_class((d.get("problem") or {}).get("name")).__module__)
    except SceneError:
        pass
    if method.get("integration") is not None:
        from .integration import schemes

        scheme = schemes().get(method["integration"])
        if scheme is not None:
            mods.add(scheme.build.__module__)
    if method.get("name") == "pd" and method.get("model") is not None:
        from .pd.models import available_models

        model = available_models().get(method["model"])
        if model is not None:
            mods.add(model.__module__)
    if d.get("effects"):
        from .effects import EFFECTS

        mods |= {type(EFFECTS[name]).__module__ for name in d["effects"] if name in EFFECTS}
    return frozenset(mods)


@lru_cache(maxsize=1)
def dependencies() -> dict[str, str]:
    """{name: version} of the installed ``DEPENDENCIES``."""
    deps = {}
    for dep in DEPENDENCIES:
        try:
            deps[dep] = version(dep)
        except PackageNotFoundError:
            continue
    return deps


def key_of(code: str) -> str:
    """sha256 of a source hash and the installed dependency versions, 16 hex digits: what a cached
    result must match."""
    blob = f"{code}|" + "|".join(f"{k}={v}" for k, v in sorted(dependencies().items()))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def fingerprint(code: str, modules: int) -> dict[str, Any]:
    """A record's ``code``: {"code", "modules", "dependencies", "git", "key"} of a source hash and
    its number of files."""
    return {"code": code, "modules": modules, "dependencies": dependencies(), "git": _git(), "key": key_of(code)}


def difference(carried: dict[str, Any], expected: dict[str, Any]) -> str:
    """Why a record's ``code`` (``carried``) is not ``expected``: other source, or which library versions."""
    if carried.get("code") != expected["code"]:
        return f"computed by code {carried.get('code')}; the modules it uses are now {expected['code']}"
    was = carried.get("dependencies") or {}
    libs = sorted(set(was) | set(expected["dependencies"]))
    return "computed with other library versions: " + ", ".join(
        f"{k} {was.get(k, '-')} (installed {expected['dependencies'].get(k, '-')})" for k in libs
        if was.get(k) != expected["dependencies"].get(k))


def code_fingerprint(scene: Any = None, kind: str = "run", roots: Sequence[Path] | None = None) -> dict[str, Any]:
    """The fingerprint of what computes a run of ``scene`` of this kind ("run", "patch", "modes"):
    ``fingerprint`` of ``source_hash(entry_modules(scene, kind), roots)``. Without a scene, that of the
    runner's modules alone (the part every run shares)."""
    return fingerprint(*source_hash(entry_modules(scene, kind), roots))


@lru_cache(maxsize=1)
def _git() -> dict[str, Any] | None:
    roots = installed_roots()
    if not roots:
        return None
    try:
        commit = subprocess.run(["git", "-C", str(roots[0]), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(roots[0]), "status", "--porcelain", "--",
                                *(str(r / p) for r in roots for p in _PACKAGES if (r / p).is_dir())],
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": bool(dirty)}
