"""Damage: the damage map each fracture run drew (the share of broken bonds per particle)."""

from __future__ import annotations

from ..analysis import curve_key, finest_rows
from ..context import ReportContext
from ..document import fmt
from ..tables import as_float
from . import register_section


def render(ctx: ReportContext) -> None:
    """The damage map each run drew (runs/<run_id>/damage.png), of every run in a small study, else
    of each label's finest run; absent when no run drew one."""
    ok = ctx.ok
    if ok.empty or "run_id" not in ok.columns:
        return
    rows = ok.assign(curve=curve_key(ok)).sort_values(["curve", "h"], ascending=[True, False]) if len(ok) <= 12 \
        else finest_rows(ok)
    maps = [(r, ctx.out / "runs" / str(r["run_id"]) / "damage.png") for _, r in rows.iterrows()]
    maps = [(r, p) for r, p in maps if p.is_file()]
    if not maps:
        return
    ctx.doc.heading("Damage")
    ctx.doc.para("Damage of the fracture runs at their end: the share of each particle's bonds that broke "
                 "(0: intact, 1: all broken), as each run drew it.")
    for r, path in maps:
        ctx.doc.figure(path, f"{r['curve']}, h = {fmt(as_float(r.get('h'), float('nan')))}: damage")


register_section("damage_maps", render, kinds=("run",), order=80)
