"""The registry of hard cases: one module per case in ``meshverify.stability.cases``, each ending
with one ``register_case(Case(...))`` line, found by importing every module of that package.

A case says what makes it hard (``hard``), which knob it turns (``knob``, ``levels``,
``quick_levels``: the mildest two), the criterion of its verdicts (``criterion``, in words, and
``judge``, in code), and how it expands into scenes (``expand``). Scenes go through the study
machinery (``meshverify.studies``): cached, resumable, in parallel or on Dask.
"""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..errors import SceneError

__all__ = ["Case", "CaseRun", "Outcome", "Judgement", "register_case", "available_cases", "get_case"]

#: roles of the runs of a case: "test" runs get a verdict; "baseline" (the easy counterpart) and
#: "reference" (an independent value) runs are inputs of the criterion only
ROLES = ("test", "baseline", "reference")


@dataclass(frozen=True)
class CaseRun:
    """One scene of a case.

    label: the method label (a column of the matrix); level: the knob's value; scene: a scene
    dict (validated when the suite runs); kind: "run" (``meshverify run``) or "modes"
    (``meshverify modes``); budget: seconds the run may take (past it: FAIL); tag: what else
    identifies a baseline or reference run (e.g. its resolution); meta: numbers the judge needs.
    """

    label: str
    level: Any
    scene: dict[str, Any]
    role: str = "test"
    kind: str = "run"
    budget: float = 300.0
    tag: str = ""
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass
class Outcome:
    """A CaseRun with what came out of it: the result record (or the load refusal) and its key."""

    run: CaseRun
    record: dict[str, Any]
    key: str | None = None
    run_dir: str | None = None


@dataclass(frozen=True)
class Judgement:
    """What a case's criterion says about one finite, ok run: PASS, DEGRADED or FAIL, the number
    behind it (``value``, named by ``measure``), the bound it is compared with and why."""

    verdict: str
    value: float | None
    measure: str
    bound: float | None = None
    message: str = ""


@dataclass(frozen=True)
class Case:
    name: str
    title: str
    hard: str
    knob: str
    levels: tuple[Any, ...]
    quick_levels: tuple[Any, ...]
    criterion: str
    #: (levels, quick) -> the case's runs (test, baseline and reference)
    expand: Callable[[Sequence[Any], bool], list[CaseRun]]
    #: (outcome of a test run that is finite and ok, all outcomes of the case) -> Judgement
    judge: Callable[[Outcome, list[Outcome]], Judgement]
    #: (outcome of a test run) -> runs derived from it (a suggested support, dt = ratio x stable step)
    follow_up: Callable[[Outcome], list[CaseRun]] | None = None
    #: the number of the matrix cell and figure: "factor", "error", "dt ratio", "slope", ...
    measure: str = "factor"
    log_value: bool = True
    duration: str = ""
    #: (verdict table of this case) -> (title, headers, rows) of a case-specific summary table
    summary: Callable[[Any], tuple[str, list[str], list[list[Any]]]] | None = None


_CASES: dict[str, Case] = {}
_loaded = False


def register_case(case: Case) -> Case:
    _CASES[case.name] = case
    return case


def _load() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    from . import cases

    for info in sorted(pkgutil.iter_modules(cases.__path__), key=lambda m: m.name):
        if not info.name.startswith("_"):
            importlib.import_module(f"{cases.__name__}.{info.name}")


def available_cases() -> dict[str, Case]:
    """name -> Case, in the order of their modules (the order of value of issue 13)."""
    _load()
    return dict(_CASES)


def get_case(name: str) -> Case:
    cases = available_cases()
    if name not in cases:
        raise SceneError("--cases", name, sorted(cases), "is an unknown hard case")
    return cases[name]
