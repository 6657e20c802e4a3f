"""Assertions for a researcher's own test suite: verify a method with pytest as meshverify does.

    import meshverify as mv
    from meshverify.testing import assert_patch, assert_rates

    def test_my_method_converges():
        table = mv.study("studies/poisson_convergence.toml", out="out", quick=True)
        assert_rates(table, "rkpm-scni", "l2", expected=2.0, tol=0.2)

    def test_my_method_passes_the_linear_patch():
        assert_patch({"name": "my_method"}, nodes=("grid", "perturbed"), tol=1e-8)

Failures raise ``AssertionError`` with the numbers (fitted rate and the levels it was fitted on;
the patch errors of each node set), so pytest shows why. Both use the functions that the command
line and the reports use (``report.analysis.rates_table``, ``patch.run_patch_suite``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["assert_rates", "assert_patch"]


def _table(results: Any):
    import pandas as pd

    if isinstance(results, pd.DataFrame):
        return results
    if isinstance(results, Mapping) and "table" in results:  # what studies.run_study returns
        return results["table"]
    path = Path(results)
    return pd.read_parquet(path / "results.parquet" if path.is_dir() else path)


def assert_rates(results: Any, label: str, norm: str, expected: float, tol: float = 0.2,
                 finest: int | None = 3) -> float:
    """Assert that the convergence rate of curve ``label`` in ``norm`` is ``expected`` within ``tol``.

    results: the DataFrame of ``mv.study`` (or ``run_study``'s return, a results.parquet path or a
    study folder). The rate is the least-squares slope of log error against log h over the
    ``finest`` smallest spacings (None: all levels), as in the report's "finest 3" column. Returns
    the fitted rate.
    """
    from .report.analysis import rates_table

    table = _table(results)
    rates = rates_table(table, [norm])
    row = rates[(rates["curve"] == label) | (rates["label"] == label)]
    if row.empty:
        curves = sorted(set(rates["curve"])) if len(rates) else []
        raise AssertionError(f"no curve {label!r} with ok runs and a {norm} error; the curves are {curves}")
    r = row.iloc[0]
    if r["levels"] < 2:
        raise AssertionError(f"{label} {norm}: {r['levels']} level(s) with a finite error; a rate needs 2")
    fitted = float(r["fitted_finest3"] if finest == 3 else r["fitted"])
    if finest not in (3, None):
        ok = table[(table["label"] == label) & (table["status"] == "ok")].sort_values("h")
        h, e = ok["h"].to_numpy(float)[:finest], ok[f"err_{norm}"].to_numpy(float)[:finest]
        fitted = float(np.polyfit(np.log(h), np.log(e), 1)[0])
    if not abs(fitted - expected) <= tol:
        which = f"the {finest} finest levels" if finest else f"all {r['levels']} levels"
        raise AssertionError(f"{label} {norm} rate {fitted:.3f} on {which} (finest error {r['err_finest']:.3e} at "
                             f"h = {r['h_min']:g}); expected {expected:g} +- {tol:g}")
    return fitted


def assert_patch(method: Mapping[str, Any], nodes: Iterable[str] = ("grid", "perturbed", "random"),
                 spacing: float = 0.125, tol: float = 1e-8, quadratic: bool = False) -> list[dict[str, Any]]:
    """Assert that the [method] table ``method`` passes the linear patch test (and the quadratic one
    with ``quadratic``, for a basis that reproduces quadratics) on each node set: relative L2 and
    max errors below ``tol``. Returns the rows (errors per node set and patch)."""
    from .patch import run_patch_suite

    cases = [{"problem": "patch_linear", "method": dict(method)}]
    if quadratic:
        cases.append({"problem": "patch_quadratic", "method": dict(method)})
    node_sets = [{"kind": kind, "spacing": spacing, **({"seed": 1} if kind in ("perturbed", "random") else {})}
                 for kind in nodes]
    rows = run_patch_suite(node_sets, cases, tol=tol)
    failed = [r for r in rows if not r.get("passed")]
    if failed:
        lines = [f"{r.get('problem')} on {r.get('nodes')}: " + (
            f"l2 {r['l2_error']:.3e}, max {r['max_error']:.3e}" if r.get("status") == "ok" else
            f"run failed: {r.get('error')}") for r in failed]
        raise AssertionError(f"patch test above {tol:g}:\n  " + "\n  ".join(lines))
    return rows
