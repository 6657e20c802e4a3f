"""Time to reach an error level: the seconds each label needs for each of the study's error levels."""

from __future__ import annotations

import numpy as np

from ..analysis import cost_column, cost_table
from ..context import ReportContext
from ..document import fmt
from ..tables import levels, num, timed_measures
from . import register_section


def render(ctx: ReportContext) -> None:
    """The time-to-reach table over every timed error (norms and quantities with a reference);
    absent without error levels, timed runs or a curve of >= 2 levels."""
    timed = timed_measures(ctx)
    if not timed:
        return
    doc, ok, targets = ctx.doc, ctx.ok, levels(ctx)
    doc.heading("Time to reach an error level", 3)
    frame = ok.assign(**{f"err_m{k}": num(ok, col) for k, (_, col) in enumerate(timed)})
    table = cost_table(frame, [f"m{k}" for k in range(len(timed))], targets)
    doc.para(f"Seconds ({cost_column(ok)}) each label needs to reach the error level (a norm's relative error, or a "
             "quantity's relative error against its reference), interpolated linearly in "
             "log t against log error between neighbouring runs of its own curve. \"not reached\": "
             "its finest run is still above the level; \"<= t (at or below)\": its cheapest run is already "
             "below the level, so the label reaches it at or below that run's time t.")
    rows = []
    for _, r in table.iterrows():
        row = [r["curve"], timed[int(r["norm"][1:])][0], f"{fmt(r['err_min'])} .. {fmt(r['err_max'])}"]
        for lv in targets:
            v = r[repr(lv)]
            if np.isfinite(v):
                row.append(fmt(v))
            elif r[f"above_{lv!r}"]:
                row.append(f"<= {fmt(r['t_min'])} (at or below)")
            else:
                row.append("not reached")
        rows.append(row)
    doc.table(["label", "norm or quantity", "error range", *[f"t to {fmt(lv)} [s]" for lv in targets]], rows)


register_section("time_to_reach", render, kinds=("run",), order=21)
