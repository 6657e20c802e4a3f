"""Quantities of interest: each run's quantities, their relative errors where the reference is
meaningful, and those errors against h, n_dof and time."""

from __future__ import annotations

import numpy as np

from .. import figures as figs
from ..analysis import cost_column, curve_key, finest_rows
from ..context import ReportContext
from ..document import fmt
from ..tables import as_float, curves, has_times, quantity_info
from . import register_section


def render(ctx: ReportContext) -> None:
    """Quantities of interest (q_<name>_value, and q_<name>_rel_error where the reference is
    meaningful: see ``quantity_info``) of every run, or of each label's finest run in a large study."""
    info = quantity_info(ctx)
    ok = ctx.ok
    if not info or ok.empty:
        return
    names = list(info)
    nan = float("nan")
    ctx.doc.heading("Quantities of interest")
    every = len(ok) <= 40  # small studies: every run; larger ones: each label's finest
    fin = ok.assign(_k=curve_key(ok)).sort_values(["_k", "h"]).assign(curve=lambda d: d["_k"]) if every \
        else finest_rows(ok)
    relative = {q: info[q].relative for q in names}
    headers = ["label", "h"]
    for q in names:
        headers += [f"{q}", f"{q} rel. error"] if relative[q] else [q]
    rows = []
    for _, r in fin.iterrows():
        row = [r["curve"], fmt(as_float(r.get("h"), nan))]
        for q in names:
            row.append(fmt(as_float(r.get(f"q_{q}_value"), nan)))
            if relative[q]:
                row.append(fmt(as_float(r.get(f"q_{q}_rel_error"), nan)))
        rows.append(row)
    which = "of every run." if every else "at each label's finest run."
    ctx.doc.para(("Value and relative error against the reference " if any(relative.values()) else "Value ") + which)
    ctx.doc.table(headers, rows)
    refs = [[q, info[q].reference] for q in names if relative[q] and info[q].reference]
    if refs:
        ctx.doc.table(["quantity", "reference"], refs)
    reasons: dict[str, list[str]] = {}
    for q in names:
        if not relative[q]:
            reasons.setdefault(info[q].why, []).append(q)
    for why, qs in reasons.items():
        ctx.doc.para(f"{', '.join(qs)}: {why}; shown by value only.")
    colour = ctx.colour()
    for q in (q for q in names if relative[q]):
        col = f"q_{q}_rel_error"
        lines = curves(ok, {"h": "h", "n_dof": "n_dof", "err": col})
        lines = {k: v for k, v in lines.items() if (np.isfinite(v["err"]) & (v["err"] > 0)).sum() >= 2}
        if not lines:
            continue
        path = figs.convergence_figure(lines, q, {}, ctx.figdir / f"quantity_{q}.png", colour)
        ctx.figure(path, f"relative error of {q} against its reference, by h (left) and n_dof (right), "
                         "fitted slopes in the legend")
        if has_times(ok):
            tc = cost_column(ok)
            timed = curves(ok, {"t_total": tc, "err": col, "h": "h"})
            timed = {k: v for k, v in timed.items() if k in lines}
            path = figs.cost_figure(timed, q, ctx.figdir / f"cost_{q}.png", colour, xlabel=f"{tc} [s]")
            ctx.figure(path, f"relative error of {q} against {tc}; ringed points form the Pareto front")


register_section("quantities", render, kinds=("run",), order=30)
