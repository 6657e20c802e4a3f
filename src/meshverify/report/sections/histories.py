"""Time histories: what the explicit runs recorded in time, each probe and the energies against t."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from .. import figures as figs
from ..analysis import curve_key
from ..context import ReportContext
from ..document import fmt
from ..tables import file_stem, is_reference, num
from . import register_section


def render(ctx: ReportContext) -> None:
    """What each run recorded in time (result.json "history": ``t``, the energies and the problem's
    probes). One figure per probe (tip displacement, rms deviation, ...), one line per run, on a log
    axis when the probe is positive and spans a decade or more (growth), with the reference method's
    finest run (``is_reference``) drawn in every other panel; and the energies of each label's finest
    run. Absent when no ok run recorded a history."""
    ok = ctx.ok
    if ok.empty or "run_id" not in ok.columns:
        return
    keys, hs = curve_key(ok), num(ok, "h")
    runs: dict[str, list[tuple[float, dict[str, Any]]]] = {}
    for i in ok.index:
        history = (ctx.records.get(str(ok.loc[i, "run_id"])) or {}).get("history")
        if isinstance(history, dict) and len(history.get("t") or []) >= 2:
            runs.setdefault(str(keys.loc[i]), []).append((float(hs.loc[i]), history))
    if not runs:
        return
    for series in runs.values():  # coarsest first, finest last
        series.sort(key=lambda r: -r[0] if np.isfinite(r[0]) else 0.0)
    curves = sorted(runs)
    references = _reference_curves(ok, keys)
    probes = list(dict.fromkeys(k for c in curves for _, hist in runs[c] for k in hist
                                if k not in (*figs.ENERGIES, "t", "dt")))
    ctx.doc.heading("Time histories")
    ctx.doc.para('What the explicit runs recorded in time (result.json "history"): each probe against t, one '
                 "line per run, and the energies of each label's finest run.")
    colour = ctx.colour()
    for probe in probes:
        panels: dict[str, list[tuple[str, np.ndarray, np.ndarray]]] = {}
        for c in curves:
            for h, hist in runs[c]:
                t, y = _series(hist, "t"), _series(hist, probe)
                if y is not None and t is not None and y.shape == t.shape and np.isfinite(y).any():
                    panels.setdefault(c, []).append((f"h = {fmt(h)}", t, y))
        if not panels:
            continue
        values = np.concatenate([y[np.isfinite(y)] for runs_ in panels.values() for _, _, y in runs_])
        if not np.any(values != 0):
            ctx.note(f"history: probe {probe} is 0 throughout every run, not drawn")
            continue
        log = bool(np.all(values > 0) and values.max() >= 10 * values.min())
        ref_curve = next((c for c in panels if c in references), None)
        reference = None
        if ref_curve is not None and len(panels) > 1:
            _, t_ref, y_ref = panels[ref_curve][-1]  # its finest run
            reference = (f"{ref_curve} {panels[ref_curve][-1][0]} (reference)", t_ref, y_ref)
        path = figs.probe_figure(panels, probe, ctx.figdir / f"history_{file_stem(probe)}.png", colour, log=log,
                                 reference=reference)
        one = all(len(v) == 1 for v in panels.values())
        ctx.figure(path, f"{probe} against t, " + ("one line per run" if one else "one panel per label, one line "
                                                   "per level (finest solid)")
                   + (", log axis: exponential growth is a straight line, the growth factor its last value over "
                      "its first" if log else "")
                   + (f"; grey dashed in every other panel: {reference[0]}, the reference transient"
                      if reference is not None and not one else ""))
    energies = {c: (f"h = {fmt(runs[c][-1][0])}", runs[c][-1][1]) for c in curves
                if any(k in runs[c][-1][1] for k in figs.ENERGIES)}
    if energies:
        path = figs.energy_figure(energies, ctx.figdir / "history_energies.png")
        ctx.figure(path, "energies against t at each label's finest run (channels that stay 0 are left out); "
                         "dashed: the balance H(t) - H(0), whose drift is the integrator's energy error")


def _reference_curves(ok: pd.DataFrame, keys: pd.Series) -> set[str]:
    """The curves whose runs are of a reference method (``is_reference``; none without a "method")."""
    if "method" not in ok.columns:
        return set()
    methods = ok["method"].astype(str)
    reference = {m: is_reference(m) for m in methods.unique()}
    return {str(keys.loc[i]) for i, m in methods.items() if reference[m]}


def _series(history: dict[str, Any], key: str) -> np.ndarray | None:
    """``history[key]`` as a float array; None when absent or not numbers."""
    try:
        return np.asarray(history[key], dtype=float)
    except (KeyError, TypeError, ValueError):
        return None


register_section("histories", render, kinds=("run",), order=60)
