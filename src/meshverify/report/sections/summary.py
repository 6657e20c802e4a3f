"""Summary: what the study is, how many runs finished, its curves, norms, error levels and sweeps."""

from __future__ import annotations

from ..analysis import curve_key
from ..context import ReportContext
from ..document import fmt, fmt_int
from ..tables import levels, norms_with_values, timed_measures, value
from . import register_section, study_kinds


def render(ctx: ReportContext) -> None:
    """The summary table; a note when no run finished ok, or when no section serves the study's kind."""
    doc, df, study, kind = ctx.doc, ctx.df, ctx.study, ctx.kind
    doc.heading("Summary")
    if study.get("description"):
        doc.para(str(study["description"]))
    n_ok = len(ctx.ok)
    n_bad = len(df) - n_ok
    curves = sorted(curve_key(ctx.ok).unique()) if n_ok else []
    rows = [["kind", kind], ["runs", fmt_int(len(df))], ["ok", fmt_int(n_ok)], ["failed / not ok", fmt_int(n_bad)],
            ["curves (labels)", ", ".join(curves) or "-"]]
    if kind == "run" and norms_with_values(ctx):  # norms and levels only where a section uses them
        rows.append(["fitted norms", ", ".join(norms_with_values(ctx))])
    if kind == "run" and timed_measures(ctx):
        rows.append(["error levels", ", ".join(fmt(v) for v in levels(ctx))])
    for col in study.get("swept") or []:
        if col in df.columns:
            vals = list(dict.fromkeys(df[col].tolist()))
            rows.append([f"swept: {col}", ", ".join(value(v) for v in vals)])
        else:
            rows.append([f"swept: {col}", "(column missing from results.parquet)"])
    doc.table(["item", "value"], rows)
    if len(df) and n_ok == 0:
        ctx.note("no run finished ok: only the failures are listed below")
    known = study_kinds()
    if kind not in known:
        ctx.note(f'unknown study kind "{kind}" (known: {", ".join(known)}): only the summary is shown')


register_section("summary", render, kinds=None, order=0)
