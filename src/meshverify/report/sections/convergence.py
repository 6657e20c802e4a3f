"""Convergence: error against h and n_dof per norm, and the fitted rates judged against the expected ones."""

from __future__ import annotations

import numpy as np

from .. import figures as figs
from ..analysis import curve_key, rates_table
from ..context import ReportContext
from ..document import fmt, fmt_int, fmt_rate
from ..tables import as_float, curves, max_levels, norms, norms_with_values, num, usable
from . import register_section


def render(ctx: ReportContext) -> None:
    """Error vs h and vs n_dof per norm, and the rates table (fitted vs expected); absent when the
    study measures no error norm (its results are then its quantities)."""
    doc = ctx.doc
    if not norms_with_values(ctx):
        return
    ok = ctx.ok
    if not np.isfinite(num(ok, "h")).any():
        ctx.note('column "h" is missing or empty: convergence rates cannot be fitted')
        return
    fitted_norms = [n for n in norms(ctx) if usable(ctx, n, "convergence")]
    if not any(max_levels(ok, f"err_{n}") >= 2 for n in fitted_norms):
        ctx.note("every label has a single refinement level: no convergence to show (a slope needs >= 2 levels)")
        return
    doc.heading("Convergence")
    doc.para("Relative errors of the ok runs, one line per label. The fitted slope is np.polyfit of log error on "
             "log h over all of a label's runs (and over its three finest levels); dashed triangles show the "
             "expected slope where the study gives one.")
    colour = ctx.colour()
    expected_rates = ctx.study.get("expected_rates") or {}
    for norm in fitted_norms:
        lines = curves(ok, {"h": "h", "n_dof": "n_dof", "err": f"err_{norm}"})
        lines = {k: v for k, v in lines.items() if np.isfinite(v["err"]).any()}
        expected = {}
        for name in lines:
            label = str(ok.loc[curve_key(ok) == name, "label"].iloc[0]) if "label" in ok.columns else name
            rate = (expected_rates.get(label) or {}).get(norm)
            if rate is not None:
                expected[name] = as_float(rate, float("nan"))
        path = figs.convergence_figure(lines, norm, expected, ctx.figdir / f"convergence_{norm}.png", colour)
        ctx.figure(path, f"{norm} error against node spacing h (left) and n_dof (right), fitted slopes in the legend")

    doc.heading("Convergence rates", 3)
    asymptotic = ctx.study.get("asymptotic") or {}
    table = rates_table(ok, fitted_norms, expected_rates, ctx.tolerance, asymptotic)
    if table.empty:
        doc.para("No label has a finite error in a fitted norm.")
        return
    doc.para(f"PASS when |fitted - expected| <= {ctx.tolerance:g}, fitted over the judged range: the levels "
             "where the study states the rate holds (h <= h_max), else the three finest levels (all levels "
             'where there are fewer); "-" = no expected rate given; "n/a" = expected rate given but fewer '
             'than 2 levels; "pre-asymptotic" = fewer than 2 levels in the stated range (the reason follows '
             "the table). A FAIL in the stated range stays FAIL.")
    rows = []
    for _, r in table.iterrows():
        fitted = fmt_rate(r["fitted"]) if np.isfinite(r["fitted"]) else "needs >= 2 levels"
        fitted3 = fmt_rate(r["fitted_finest3"]) if np.isfinite(r["fitted_finest3"]) else "-"
        judged = fmt_rate(r["fitted_range"]) if np.isfinite(r["fitted_range"]) else (
            fitted3 if r["range"] == "3 finest" else ("-" if r["range"].startswith("h <=") else fitted))
        rows.append([r["curve"], r["norm"], fmt_int(r["levels"]), fmt(r["h_min"]), fmt(r["err_finest"]), fitted,
                     fitted3, r["range"], judged, fmt_rate(r["expected"]), r["result"]])
    doc.table(["label", "norm", "levels", "finest h", "error at finest h", "fitted rate (all)", "rate (3 finest)",
               "judged range", "rate (judged)", "expected", "result"], rows)
    for (label, norm), reason in {(r["label"], r["norm"]): r["reason"] for _, r in table.iterrows()
                                  if r["result"] == "pre-asymptotic"}.items():
        doc.para(f"{label} {norm}: pre-asymptotic at these levels. {reason}")
    for label, per_norm in asymptotic.items():
        for norm, stated in (per_norm or {}).items():
            if any((table["label"] == label) & (table["norm"] == norm) & (table["result"] != "pre-asymptotic")):
                doc.para(f"{label} {norm}: judged for h <= {float(stated['h_max']):g} only. {stated.get('reason', '')}")
    single = sorted(set(table.loc[table["levels"] < 2, "curve"]))
    if single:
        ctx.note(f"{', '.join(single)}: a single refinement level, no slope (needs >= 2 levels)")
    labels = set(ok["label"].astype(str)) if "label" in ok.columns else set()
    unknown = sorted(set(map(str, expected_rates)) - labels)
    if unknown:
        ctx.note(f"expected_rates names labels with no ok run: {', '.join(unknown)}")


register_section("convergence", render, kinds=("run",), order=10)
