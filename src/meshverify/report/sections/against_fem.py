"""Against the reference: every label's quantities next to the reference method's run at the same h."""

from __future__ import annotations

import numpy as np

from ..analysis import curve_key
from ..context import ReportContext
from ..document import fmt
from ..tables import as_float, is_reference, num, quantity_info
from . import register_section


def render(ctx: ReportContext) -> None:
    """Every label's quantities against the reference run (``is_reference``: the scikit-fem method)
    at the same h, where the study runs exactly one reference curve next to other methods:
    (q - q_ref) / |q_ref| in percent. The question a verification study asks of a meshfree method:
    how far from the reference on the same problem and resolution (the Taylor bar's L_f and R_f,
    the SPH plate's period)."""
    ok = ctx.ok
    info = quantity_info(ctx)
    if ok.empty or not info or "method" not in ok.columns or "h" not in ok.columns:
        return
    keys = curve_key(ok)
    methods = ok["method"].astype(str)
    reference = methods.map({m: is_reference(m) for m in methods.unique()}).astype(bool)
    ref_curves = sorted(set(keys[reference]))
    others = sorted(set(keys[~reference]))
    if len(ref_curves) != 1 or not others:
        return
    ref_rows = ok[keys == ref_curves[0]]
    # quantities with a meaningful reference only (not balances around 0, not indicators without one)
    names = [q for q in info if info[q].relative and f"q_{q}_value" in ok.columns
             and np.isfinite(num(ref_rows, f"q_{q}_value")).any()]
    if not names:
        return
    ctx.doc.heading(f"Against the FEM reference ({ref_curves[0]}) at the same h", 3)
    ctx.doc.para(f"(q - q_ref) / |q_ref| in percent, q_ref the value of {ref_curves[0]} at the same nodal spacing; "
                 "every level where both ran.")
    ref = {float(h): r for h, r in zip(num(ref_rows, "h"), ref_rows.to_dict("records"), strict=True)}
    nan = float("nan")
    rows = []
    for name in others:
        sub = ok[keys == name]
        for h, r in sorted(zip(num(sub, "h"), sub.to_dict("records"), strict=True), key=lambda t: -t[0]):
            base = ref.get(float(h))
            if base is None:
                continue
            row = [name, fmt(h)]
            for q in names:
                v, b = as_float(r.get(f"q_{q}_value"), nan), as_float(base.get(f"q_{q}_value"), nan)
                row.append(f"{100 * (v - b) / abs(b):+.2f} %" if np.isfinite(v) and np.isfinite(b) and b != 0 else "-")
            rows.append(row)
    if rows:
        ctx.doc.table(["label", "h", *names], rows)


register_section("against_fem", render, kinds=("run",), order=40)
