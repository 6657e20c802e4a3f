"""Observed order and extrapolated values: each quantity under refinement, Richardson-extrapolated."""

from __future__ import annotations

import math

from ..analysis import curve_key, richardson
from ..context import ReportContext
from ..tables import num, quantity_info
from . import register_section


def render(ctx: ReportContext) -> None:
    """Each quantity's values under refinement with its observed order and Richardson extrapolation
    (``analysis.richardson``), per label with at least three levels in constant ratio."""
    info = quantity_info(ctx)
    if not info or ctx.ok.empty:
        return
    ok = ctx.ok.assign(_k=curve_key(ctx.ok))
    rows = []
    for q in info:
        col = f"q_{q}_value"
        if col not in ok:
            continue
        for key, g in ok.groupby("_k", sort=True):
            g = g.sort_values("h", ascending=False)
            vals = num(g, col)
            if vals.notna().sum() < 3:
                continue
            p, q_inf = richardson(g["h"].to_numpy(float), vals.to_numpy(float))
            rows.append([q, key, " / ".join(f"{v:.5g}" for v in vals), f"{p:.2f}" if math.isfinite(p) else "-",
                         f"{q_inf:.5g}" if math.isfinite(q_inf) else "- (no monotone convergence)"])
    if not rows:
        return
    ctx.doc.heading("Observed order and extrapolated values")
    ctx.doc.para("Each quantity from the coarsest to the finest level, the order p observed on the three finest "
                 "and the Richardson extrapolation q3 + (q3 - q2) / (r^p - 1) (Roache 1998); '-' where the "
                 "differences do not shrink monotonically.")
    ctx.doc.table(["quantity", "label", "values (coarse to fine)", "observed order", "extrapolated"], rows)


register_section("richardson", render, kinds=("run",), order=50)
