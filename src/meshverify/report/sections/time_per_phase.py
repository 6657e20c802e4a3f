"""Time per phase: the seconds of each phase (neighbours, shape functions, assembly, solve) at each
label's finest run."""

from __future__ import annotations

from .. import figures as figs
from ..analysis import PHASES, phase_table
from ..context import ReportContext
from ..document import fmt, fmt_int
from ..tables import has_times
from . import register_section


def render(ctx: ReportContext) -> None:
    """The phase split figure and table; absent for untimed runs."""
    ok, doc = ctx.ok, ctx.doc
    if not has_times(ok):
        return
    doc.heading("Time per phase", 3)
    phases = phase_table(ok)
    missing = [f"t_{p}" for p in PHASES if f"t_{p}" not in ok.columns]
    if missing:
        ctx.note(f"timing columns missing: {', '.join(missing)} (drawn as 0, counted in 'other')")
    if phases.empty:
        doc.para("No finest run to split.")
        return
    path = figs.phase_figure(phases, ctx.figdir / "time_split.png")
    ctx.figure(path, "seconds per phase at each label's finest run (other = t_total minus the phases shown)")
    doc.table(["label", "h", "n_dof", *[f"{p} [s]" for p in PHASES], "other [s]", "total [s]"],
              [[r["curve"], fmt(r["h"]), fmt_int(r["n_dof"]), *[fmt(r[p]) for p in PHASES], fmt(r["other"]),
                fmt(r["total"])] for _, r in phases.iterrows()])


register_section("time_per_phase", render, kinds=("run",), order=23)
