"""Failed runs: every run whose status is not "ok", with its error message."""

from __future__ import annotations

from ..context import ReportContext
from ..tables import present, value
from . import register_section


def render(ctx: ReportContext) -> None:
    """The table of the runs that did not finish ok; absent when every run did."""
    doc, df = ctx.doc, ctx.df
    if "status" not in df.columns or df.empty:
        return
    bad = df[df["status"].astype(str) != "ok"]
    if bad.empty:  # the summary counts them: 0
        return
    doc.heading("Failed runs")
    shown = {"run_id", "label", "problem", "method", "status", "error"}
    swept = [c for c in dict.fromkeys(ctx.study.get("swept") or []) if c in df.columns and c not in shown]
    doc.para(f"{len(bad)} of {len(df)} runs did not finish ok (run_id: first 12 characters of runs/<run_id>).")
    rows = []
    for _, r in bad.iterrows():
        rows.append([str(r.get("run_id", "-"))[:12], value(r.get("label")), value(r.get("problem")),
                     value(r.get("method")), *[value(r.get(c)) for c in swept], value(r.get("status")),
                     value(r.get("error")) if present(r.get("error")) else "(no message recorded)"])
    doc.table(["run_id", "label", "problem", "method", *swept, "status", "error"], rows)


register_section("failures", render, kinds=None, order=90)
