"""One verdict per (case, method label, level): PASS, DIAGNOSED, NOT MEASURED, DEGRADED or FAIL.

The order of the checks (``classify``):

1. refused at load (a SceneError from the loader: a capability mismatch, a value outside its
   bounds): DIAGNOSED, the message is the loader's (it names the key, the value and what is allowed);
2. an unexpected exception (the record has a traceback, or an error that is not a meshverify
   error): FAIL;
3. stopped with a meshverify diagnosis (``status = "failed"`` with a SolveError or SceneError
   message: singular moment matrix, time step above the stable one, tensile growth): DIAGNOSED;
   but a NaN that only the runner's last guard caught ("the solution has n non-finite values",
   "quantities.x is not finite"): FAIL, since the method itself said nothing;
4. a non-finite number anywhere in the record (errors, quantities, dynamics, history, timings),
   a quantity without a value, or a run past its time budget: FAIL (silent);
5. otherwise the case's own criterion (``Case.judge``): PASS (within its accuracy bound),
   DEGRADED (finite and ok, outside it, with the factor), NOT MEASURED (finite and ok, but the
   run has nothing the criterion can compare: counted apart, never a PASS) or FAIL (e.g. an energy
   blow-up that no monitor stopped). A PASS or DEGRADED without a finite number is a FAIL: no
   verdict passes without a measurement.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from typing import Any

from .registry import Judgement

__all__ = ["VERDICTS", "classify", "nonfinite_paths", "screen"]

#: worst first (the order of the matrix's cell colour and of the summary)
VERDICTS = ("FAIL", "DEGRADED", "NOT MEASURED", "DIAGNOSED", "PASS")
_DIAGNOSES = ("SceneError", "SolveError", "MeshverifyError")
_PREFIX = re.compile(r"^([A-Za-z_][A-Za-z0-9_.]*(Error|Exception|Interrupt|Warning|Exit)): ")
#: the runner's last guards against NaN (meshverify.run): they stop a NaN from being reported as ok,
#: but the NaN came out of the method undiagnosed, so the verdict stays FAIL
_GUARDS = ("non-finite values of", "is not finite (", "are not finite (")
#: parts of a record that are inputs or environment, not results
_SKIP = ("scene", "environment", "notes", "version", "scene_key", "error", "traceback")


def nonfinite_paths(record: Any, prefix: str = "") -> Iterator[str]:
    """Dotted paths of the NaN / inf numbers in a (JSON) record, skipping its inputs."""
    if isinstance(record, dict):
        for k, v in record.items():
            if not prefix and k in _SKIP:
                continue
            yield from nonfinite_paths(v, f"{prefix}{k}.")
    elif isinstance(record, list | tuple):
        bad = [i for i, v in enumerate(record) if isinstance(v, float) and not math.isfinite(v)]
        if bad:
            yield f"{prefix.rstrip('.')}[{bad[0]}]" + (f" (and {len(bad) - 1} more)" if len(bad) > 1 else "")
        for i, v in enumerate(record):
            if isinstance(v, dict | list):
                yield from nonfinite_paths(v, f"{prefix}{i}.")
    elif isinstance(record, float) and not math.isfinite(record):
        yield prefix.rstrip(".")


def screen(record: dict[str, Any], budget: float | None) -> tuple[str, str] | None:
    """Steps 1-4 of ``classify``: (verdict, message), or None when the case's criterion decides."""
    status = record.get("status")
    error = str(record.get("error") or "")
    if status == "refused":
        return "DIAGNOSED", f"refused at load: {error}"
    if record.get("traceback"):
        last = record["traceback"].strip().splitlines()[-1]
        return "FAIL", f"unexpected exception: {error or last}"
    if status != "ok":
        m = _PREFIX.match(error)
        if m and m.group(1).split(".")[-1] not in _DIAGNOSES:
            return "FAIL", f"unexpected exception: {error}"
        if not error.strip():
            return "FAIL", f"status {status!r} without a diagnosis"
        if any(g in error for g in _GUARDS):
            return "FAIL", ("non-finite numbers from the method, caught only by the runner's last guard (no "
                            f"diagnosis of a cause): {error}")
        return "DIAGNOSED", (error[m.end():] if m else error)
    bad = list(nonfinite_paths(record))
    if bad:
        return "FAIL", f"status ok with non-finite numbers at {', '.join(bad[:4])}"
    for name, q in (record.get("quantities") or {}).items():
        if not isinstance(q, dict) or q.get("value") is None:
            return "FAIL", f"status ok but quantity {name!r} has no value"
    total = (record.get("timings") or {}).get("total")
    if budget is not None and total is not None and total > budget:
        return "FAIL", f"ran {total:.1f} s, past its time budget of {budget:.0f} s without a stop"
    return None


def classify(record: dict[str, Any], budget: float | None, judge) -> Judgement:
    """The verdict of one run: ``screen`` first, then ``judge()`` (the case's criterion)."""
    s = screen(record, budget)
    if s is not None:
        return Judgement(s[0], None, "", None, s[1])
    try:
        j = judge()
    except Exception as exc:  # noqa: BLE001 - a criterion that cannot be evaluated is not a pass
        return Judgement("FAIL", None, "", None, f"criterion could not be evaluated: {type(exc).__name__}: {exc}")
    if j.verdict not in VERDICTS:
        raise ValueError(f"a judge returned the verdict {j.verdict!r}; allowed: {VERDICTS}")
    if j.verdict in ("PASS", "DEGRADED") and (j.value is None or not math.isfinite(j.value)):
        return Judgement("FAIL", j.value, j.measure, j.bound, f"the criterion's number is not finite ({j.value}): "
                         + j.message)
    return j
