"""Cost of accuracy: how the runs were timed, the headline (time and memory to each error level), the
cost of verifying, and error against time with the Pareto front, per setting."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .. import figures as figs
from ..analysis import MEMORY_COLUMN, cost_column, cost_table, curve_key, finest_rows, pareto_front, with_memory
from ..context import ReportContext
from ..document import fmt, fmt_int
from ..tables import (
    MEMORY_FLOOR_MB,
    curves,
    has_times,
    levels,
    measured_memory,
    measures,
    norms_with_values,
    num,
    settings,
)
from . import register_section


def render(ctx: ReportContext) -> None:
    """Error vs time with the Pareto front and the headline, per setting; "Cost" (the time alone,
    the later sub-sections) when the study measures no error."""
    doc = ctx.doc
    ok = ctx.ok
    if ok.empty:
        return
    if not has_times(ok):
        ctx.note('column "t_total" is missing or empty: the cost of accuracy cannot be shown')
        return
    doc.heading("Cost of accuracy" if measures(ctx) else "Cost")
    tc = cost_column(ok)
    what = ("solution time t_solution (nodes, shape functions, integration, assembly, solve, effects; "
            "without error norms, quantities, output and compilation)" if tc == "t_solution" else
            "total time per run t_total (this table has no t_solution: it includes the verification)")
    doc.para(f"Cost is the {what}, in seconds.")
    _timing_note(ctx, ok)
    by_setting = settings(ok)
    all_keys = curve_key(ok)
    if len(by_setting) > 1:
        doc.para("The study mixes settings (" + "; ".join(s for s, _, _ in by_setting) + "): times are compared "
                 "within one setting only, so each has its own headline, figures and Pareto front.")
    measured = norms_with_values(ctx)
    colour = ctx.colour()
    for setting, sub, suffix in by_setting:
        _memory_cost(ctx, measured, levels(ctx), colour, sub, suffix, setting, all_keys)
    if tc == "t_solution" and (num(ok, "t_verify") > 0).any():
        doc.para("What verifying costs, per label at its finest run (t_verify: error norms, quantities, output "
                 "fields), next to what the solution costs:")
        fin = finest_rows(ok)
        doc.table(["label", "n_dof", "t_solution [s]", "t_verify [s]", "t_compile [s]"],
                  [[str(fin.loc[i, "curve"]), fmt_int(fin.loc[i, "n_dof"]), fmt(fin.loc[i, "t_solution"]),
                    fmt(fin.loc[i, "t_verify"]), fmt(fin.loc[i].get("t_compile", np.nan))] for i in fin.index])
    for setting, sub, suffix in by_setting:
        keys = all_keys.loc[sub.index]
        where = f" ({setting})" if setting else ""
        for norm in measured:
            lines = curves(sub, {"t_total": tc, "err": f"err_{norm}", "h": "h"}, all_keys)
            path = figs.cost_figure(lines, norm, ctx.figdir / f"cost_{norm}{suffix}.png", colour,
                                    xlabel=f"{tc} [s]", title=setting)
            ctx.figure(path, f"{norm} error against {tc}{where}; ringed points form the Pareto front")
            t, e = num(sub, tc).to_numpy(), num(sub, f"err_{norm}").to_numpy()
            front = pareto_front(t, e)
            if front.any():
                idx = np.flatnonzero(front)
                idx = idx[np.argsort(t[idx])]
                doc.para(f"Pareto front ({norm}{', ' + setting if setting else ''}): the runs no other run of "
                         "this setting beats in both time and error.")
                doc.table(["label", "h", "n_dof", f"{tc} [s]", f"error ({norm})"],
                          [[keys.iloc[i], fmt(num(sub, "h").iloc[i]), fmt_int(num(sub, "n_dof").iloc[i]), fmt(t[i]),
                            fmt(e[i])] for i in idx])


def _reached(r: pd.Series, lv: float) -> tuple[float, bool]:
    """(cost to reach level ``lv``, whether it is "at or below") of a ``cost_table`` row: the
    interpolated cost; where the label's cheapest run is already below the level, that run's cost
    (the level is reached at or below it); NaN where the finest run is still above it."""
    t = float(r[repr(lv)])
    if np.isfinite(t):
        return t, False
    if bool(r.get(f"above_{lv!r}", False)) and np.isfinite(float(r["t_min"])):
        return float(r["t_min"]), True
    return float("nan"), False


def _cell(value: float, at_or_below: bool) -> str:
    if not np.isfinite(value):
        return "-"
    return f"<= {fmt(value)} (at or below)" if at_or_below else fmt(value)


def _memory_cost(ctx: ReportContext, norms: list[str], levels: list[float], colour, rows: pd.DataFrame,
                 suffix: str, setting: str, keys: pd.Series) -> None:
    """Sub-sections where the runs recorded their memory: the headline (time and memory each label
    needs to reach each error level in the first norm, with the ratio to the fastest label of the
    same setting), error against memory, and the memory to reach each level (interpolated as the
    time is). ``rows``: the ok runs of one setting (``setting_key``), figures suffixed ``suffix``.

    A label whose cheapest run is already below a level counts at that run's time, marked "at or
    below" (it reaches the level no later). Memory below ``MEMORY_FLOOR_MB`` added (0 MB: the run
    lived in memory its process already held) is no measurement: not drawn, interpolated or ranked."""
    ok = with_memory(rows)
    raw = num(ok, MEMORY_COLUMN)
    ok = ok.assign(**{MEMORY_COLUMN: measured_memory(raw)})
    mem = num(ok, MEMORY_COLUMN)
    if not norms or not np.isfinite(mem).any():
        return
    doc, tc = ctx.doc, cost_column(ok)
    norm = norms[0]
    where = f" ({setting})" if setting else ""
    unmeasured = int((np.isfinite(raw) & ~np.isfinite(mem)).sum())
    if levels:
        times = cost_table(ok, [norm], levels, keys=keys)
        memory = cost_table(ok, [norm], levels, cost=MEMORY_COLUMN, keys=keys)
        if len(times):
            doc.heading(f"Headline: what each accuracy costs{where}", 3)
            doc.para(f"For each label, the {tc} [s] and the memory its run added to the process [MB] needed "
                     f"to reach each relative {norm} error, interpolated along its own curve (log-log between "
                     "neighbouring levels), and the time over the fastest label's at that level"
                     f"{' in this setting' if setting else ''}. \"<= t (at or below)\": the label's cheapest "
                     "run is already below the level, so it reaches the level at or below that run's cost; it "
                     "counts for the fastest at that cost (a ratio against such a time is a lower bound, the "
                     "label's own ratio an upper bound). \"-\": not reached (finest run above it).")
            if unmeasured:
                doc.para(f"{unmeasured} run(s) added less than {MEMORY_FLOOR_MB:g} MB (they lived in memory their "
                         "process already held, so what they need is not measured): their memory is left out of "
                         "the memory columns and figures.")
            reached = {lv: [_reached(r, lv) for _, r in times.iterrows()] for lv in levels}
            fastest = {lv: min((t for t, _ in reached[lv] if np.isfinite(t)), default=float("nan"))
                       for lv in levels}
            mem_by = memory.set_index("curve") if len(memory) else None
            table_rows = []
            for k, (_, r) in enumerate(times.iterrows()):
                row = [r["curve"]]
                for lv in levels:
                    t, below = reached[lv][k]
                    m, m_below = (_reached(mem_by.loc[r["curve"]], lv) if mem_by is not None
                                  and r["curve"] in mem_by.index else (float("nan"), False))
                    ratio = t / fastest[lv] if np.isfinite(t) and fastest[lv] > 0 else float("nan")
                    row += [_cell(t, below), f"{ratio:.2f}" if np.isfinite(ratio) else "-", _cell(m, m_below)]
                table_rows.append(row)
            doc.table(["label", *[h for lv in levels for h in (f"{tc} to {fmt(lv)} [s]", "x fastest",
                                                               f"memory to {fmt(lv)} [MB]")]], table_rows)
    for n in norms:
        lines = curves(ok, {"t_total": MEMORY_COLUMN, "err": f"err_{n}", "h": "h"}, keys)
        if not any(len(d[(d["t_total"] > 0) & (d["err"] > 0)]) for d in lines.values()):
            continue
        path = figs.cost_figure(lines, n, ctx.figdir / f"memory_{n}{suffix}.png", colour,
                                xlabel="memory added by the run [MB] (peak resident set minus its start)",
                                title=setting, quantity="memory")
        ctx.figure(path, f"{n} error against the memory each run added{where} (runs that added less than "
                         f"{MEMORY_FLOOR_MB:g} MB are not drawn: not measured); ringed points form the Pareto front")


def _timing_note(ctx: ReportContext, ok: pd.DataFrame) -> None:
    """How the times were taken: repeats and their spread, and the runs measured while the 1-minute
    load average exceeded the machine's cores (crossed in the cost figures)."""
    repeat = num(ok, "repeat")
    if np.isfinite(repeat).any() and np.nanmax(repeat) > 1:
        spread = num(ok, "t_solution_spread")
        spread = spread[np.isfinite(spread)]
        text = (f"Each solution was timed {int(np.nanmax(repeat))} times after an untimed warm-up; t_solution is "
                "the minimum.")
        if spread.size:
            text += (f" The spread (max - min) / min over the repeats is {np.median(spread):.1%} in the median run "
                     f"and {np.max(spread):.1%} at most.")
        ctx.doc.para(text)
    if "loaded" in ok.columns:
        loaded = ok["loaded"].fillna(False).astype(bool)
        load = np.fmax(num(ok, "load_start"), num(ok, "load_end"))
        if np.isfinite(load).any():
            text = (f"1-minute load average during the runs: {np.nanmin(load):.2f} to {np.nanmax(load):.2f} "
                    "(the study's own workers included). ")
            if loaded.any():
                names = [f"{n} h={fmt(h)}" for n, h in zip(curve_key(ok)[loaded], num(ok[loaded], "h"), strict=True)]
                more = f" and {len(names) - 8} more" if len(names) > 8 else ""
                text += (f"{int(loaded.sum())} of {len(ok)} runs were measured while it exceeded the cores; they are "
                         "crossed in the cost figures and their times are upper bounds: "
                         + ", ".join(names[:8]) + more + ".")
            else:
                text += "No run was measured while it exceeded the cores."
            ctx.doc.para(text)


register_section("cost", render, kinds=("run",), order=20)
