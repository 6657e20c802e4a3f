"""Time and memory per run: the time and the peak resident memory of each run, where recorded."""

from __future__ import annotations

import numpy as np

from ..analysis import cost_column, curve_key, finest_rows
from ..context import ReportContext
from ..document import fmt, fmt_int
from ..tables import MEMORY_FLOOR_MB, as_float, has_times, num
from . import register_section


def render(ctx: ReportContext) -> None:
    """Time and peak memory of every run (each label's finest in a large study), where the records
    carry the peak resident set (``peak_rss_mb``; ``rss_start_mb`` is what the process held when the
    run began, so the run added at most the difference); absent for untimed runs."""
    ok = ctx.ok
    if not has_times(ok) or "peak_rss_mb" not in ok.columns or not np.isfinite(num(ok, "peak_rss_mb")).any():
        return
    every = len(ok) <= 40
    rows = ok.assign(curve=curve_key(ok)).sort_values(["curve", "h"], ascending=[True, False]) if every \
        else finest_rows(ok)
    tc = cost_column(ok)
    nan = float("nan")
    ctx.doc.heading("Time and memory per run", 3)
    ctx.doc.para(f"{tc} and the peak resident memory of the process while the run was in it (MB), of "
                 + ("every run" if every else "each label's finest run")
                 + "; 'added' is the peak minus what the process held when the run began (the interpreter "
                 f"and loaded libraries); \"< {MEMORY_FLOOR_MB:g}\": the run lived in memory the process already "
                 "held, so what it needs is not measured.")
    ctx.doc.table(["label", "h", "n_nodes", "n_dof", f"{tc} [s]", "peak memory [MB]", "added [MB]"],
                  [[str(r["curve"]), fmt(as_float(r.get("h"), nan)), fmt_int(r.get("n_nodes")),
                    fmt_int(r.get("n_dof")), fmt(as_float(r.get(tc), nan)),
                    fmt_int(as_float(r.get("peak_rss_mb"), nan)),
                    _added(as_float(r.get("peak_rss_mb"), nan) - as_float(r.get("rss_start_mb"), nan))]
                   for _, r in rows.iterrows()])


def _added(mb: float) -> str:
    """The memory a run added as a cell: an integer MB, "< 1" below the floor of a measurement."""
    if np.isfinite(mb) and mb < MEMORY_FLOOR_MB:
        return f"< {MEMORY_FLOOR_MB:g}"
    return fmt_int(mb)


register_section("time_and_memory", render, kinds=("run",), order=22)
