"""Zero-energy modes: the mode counts per run, energy_ratio_min against h, and the mode pictures."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .. import figures as figs
from ..analysis import curve_key, fit_slope, n_levels
from ..context import ReportContext
from ..document import fmt, fmt_int, fmt_rate
from ..tables import curves, file_stem, num, present
from . import register_section


def render(ctx: ReportContext) -> None:
    """Zero-energy mode counts, energy_ratio_min vs h with slopes, and the mode pictures."""
    doc = ctx.doc
    doc.heading("Zero-energy modes")
    ok = ctx.ok
    if ok.empty:
        doc.para("No ok runs: no mode analysis to show.")
        return
    for col in ("n_zero", "n_rigid", "n_spurious", "energy_ratio_min", "energy_ratio_max", "h"):
        if col not in ok.columns:
            ctx.note(f'modes: column "{col}" is missing from results.parquet')
    keys = curve_key(ok)
    order = pd.DataFrame({"k": keys.to_numpy(), "h": -num(ok, "h").fillna(-np.inf).to_numpy()}, index=ok.index)
    order = order.sort_values(["k", "h"], kind="stable").index
    rows = [[keys.loc[i], fmt(num(ok, "h").loc[i]), fmt_int(num(ok, "n_dof").loc[i]),
             fmt_int(num(ok, "n_zero").loc[i]), fmt_int(num(ok, "n_rigid").loc[i]),
             fmt_int(num(ok, "n_spurious").loc[i]), fmt(num(ok, "energy_ratio_min").loc[i]),
             fmt(num(ok, "energy_ratio_max").loc[i])] for i in order]
    doc.para("Zero eigenvalues of the stiffness matrix: rigid-body modes are expected, any other zero "
             "(spurious) mode means an unstable discretisation. energy_ratio_min is the smallest non-rigid "
             "energy ratio.")
    doc.table(["label", "h", "n_dof", "n_zero", "n_rigid", "n_spurious", "energy_ratio_min", "energy_ratio_max"], rows)
    spurious = sorted({keys.loc[i] for i in ok.index if num(ok, "n_spurious").loc[i] > 0})
    if spurious:
        doc.para(f"Spurious zero-energy modes found for: {', '.join(spurious)}.")

    if np.isfinite(num(ok, "energy_ratio_min")).any() and np.isfinite(num(ok, "h")).any():
        lines = curves(ok, {"h": "h", "energy_ratio_min": "energy_ratio_min"})
        path = figs.modes_figure(lines, ctx.figdir / "modes_energy_ratio.png", ctx.colour())
        ctx.figure(path, "energy_ratio_min against h, fitted slope in the legend (falling = spurious low-energy modes)")
        slope_rows = []
        for name, d in lines.items():
            p = fit_slope(d["h"], d["energy_ratio_min"])
            slope_rows.append([name, fmt_int(n_levels(d["h"], d["energy_ratio_min"])),
                               fmt_rate(p) if np.isfinite(p) else "needs >= 2 levels"])
        doc.table(["label", "levels", "slope of energy_ratio_min vs h"], slope_rows)
    else:
        ctx.note("modes: no finite energy_ratio_min with h in an ok run, no ratio plot")

    pictures, missing = _mode_pictures(ctx, order)
    if pictures:
        doc.heading("Mode pictures", 3)
        doc.para("The lowest non-rigid mode of each scheme and level, as the study drew it from the mode vector "
                 "(arrows: nodal displacements of the mode; a checkerboard or hourglass pattern is spurious).")
        for i, path, drawn in pictures:
            caption = (f"{keys.loc[i]}, h = {fmt(num(ok, 'h').loc[i])}: lowest non-rigid mode, energy_ratio_min = "
                       f"{fmt(num(ok, 'energy_ratio_min').loc[i])}")
            (ctx.figure if drawn else doc.figure)(path, caption)
    if missing:
        ctx.note(f"mode pictures listed but not found: {', '.join(dict.fromkeys(missing))}")
    if not pictures:
        ctx.note("modes: no lowest-mode picture in the run folders (runs/<run_id>/lowest_mode.png) and no mode "
                 'vector in the records (result.json "lowest_mode" and "nodes"): the report draws none, it does '
                 "not solve (meshverify modes SCENE --out DIR draws one)")


def _mode_pictures(ctx: ReportContext, order: pd.Index) -> tuple[list[tuple[Any, Path, bool]], list[str]]:
    """[(row, picture, drawn here)] for each ok modes run in ``order`` and the listed pictures not found.
    A run's picture is its mode_png, else runs/<run_id>/lowest_mode.png, else drawn (``plot_mode``,
    into figures/) from a record that kept the mode vector ("lowest_mode" and "nodes")."""
    ok = ctx.ok
    pictures, missing = [], []
    for i in order:
        rel = ok.loc[i, "mode_png"] if "mode_png" in ok.columns else None
        run_id = str(ok.loc[i, "run_id"]) if "run_id" in ok.columns else ""
        path: Path | None = None
        if present(rel) and str(rel):
            if (ctx.out / str(rel)).is_file():
                path = ctx.out / str(rel)
            else:
                missing.append(str(rel))
        if path is None and run_id and (ctx.out / "runs" / run_id / "lowest_mode.png").is_file():
            path = ctx.out / "runs" / run_id / "lowest_mode.png"
        if path is not None:
            pictures.append((i, path, False))
            continue
        record = ctx.records.get(run_id) or {}
        if "lowest_mode" in record and "nodes" in record and "scene" in record:
            from ..modes import plot_mode

            pictures.append((i, plot_mode(record, ctx.figdir / f"mode_{file_stem(run_id)}.png"), True))
    return pictures, missing


register_section("modes", render, kinds=("modes",), order=10)
