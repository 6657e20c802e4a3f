"""Render a study folder into ``report.md``, ``index.html`` and ``figures/*.png``.

Reads only what a study wrote (``DIR/study.json``, ``DIR/results.parquet`` and the run records
``DIR/runs/<run_id>/result.json``, plus the mode pictures it drew); never solves. A section appears
only when the study has what it needs (convergence: an error norm over >= 2 levels; time to reach an
error level: error levels and an error norm or a quantity with a meaningful reference over >= 2
levels; time histories: records with a "history"; failed runs: a run that did not finish ok), and
says what is missing instead of failing: absent columns, norms that were not computed.

Layout written::

    DIR/report.md                       Markdown, pipe tables, figures linked as figures/<name>.png
    DIR/index.html                      one self-contained file: inline CSS, pictures as data URIs
    DIR/figures/convergence_<norm>.png  kind run: error vs h and vs n_dof, one per fitted norm
    DIR/figures/cost_<norm>.png         kind run: error vs t_total with the Pareto front
    DIR/figures/time_split.png          kind run: seconds per phase at each curve's finest run
    DIR/figures/patch_l2.png            kind patch: L2 error per case grouped by node set
    DIR/figures/quantity_<q>.png        kind run: a quantity's relative error vs h and n_dof (meaningful reference)
    DIR/figures/history_<probe>.png     kind run, explicit runs: a recorded probe against t, per label and level
    DIR/figures/history_energies.png    kind run, explicit runs: the energies of each label's finest run
    DIR/figures/modes_energy_ratio.png  kind modes: energy_ratio_min vs h (the mode pictures are the runs')
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..atomic import atomic_path
from ..norms import PATCH_TOL
from . import figures as figs
from .analysis import (
    MEMORY_COLUMN,
    PHASES,
    RATE_TOLERANCE,
    cost_column,
    cost_table,
    curve_key,
    finest_rows,
    fit_slope,
    n_levels,
    ok_rows,
    pareto_front,
    phase_table,
    rates_table,
    setting_key,
    with_memory,
)
from .document import Document, fmt, fmt_int, fmt_rate

__all__ = ["render_report"]

#: patch-test pass threshold drawn in the patch figure (relative error)
_DEFAULT_NORMS = ("l2", "h1", "energy")


@dataclass
class _Ctx:
    out: Path
    study: dict[str, Any]
    df: pd.DataFrame
    tolerance: float
    doc: Document
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    _records: dict[str, dict[str, Any]] | None = None

    @property
    def figdir(self) -> Path:
        return self.out / "figures"

    def note(self, text: str) -> None:
        self.notes.append(text)
        self.doc.note(text)

    def figure(self, path: Path, caption: str) -> None:
        self.figures.append(path)
        self.doc.figure(path, caption)

    @property
    def ok(self) -> pd.DataFrame:
        return ok_rows(self.df)

    def colour(self) -> dict[str, Any]:
        ok = self.ok
        names = sorted(curve_key(ok).unique()) if len(ok) else []
        return figs.colours(names)

    @property
    def records(self) -> dict[str, dict[str, Any]]:
        """{run_id: runs/<run_id>/result.json} of the ok runs that wrote one (read once; an unreadable
        record is left out)."""
        if self._records is None:
            self._records = {}
            ok = self.ok
            if "run_id" in ok.columns and (self.out / "runs").is_dir():
                for run_id in ok["run_id"].astype(str):
                    path = self.out / "runs" / run_id / "result.json"
                    try:
                        record = json.loads(path.read_text(encoding="utf-8"))
                    except (OSError, ValueError):
                        continue
                    if isinstance(record, dict):
                        self._records[run_id] = record
        return self._records


def render_report(out_dir: str | Path, rate_tolerance: float | None = None) -> dict[str, Any]:
    """Write ``DIR/report.md``, ``DIR/index.html`` and ``DIR/figures/*.png`` for a study folder.

    rate_tolerance: |fitted - expected| allowed for a rate to PASS; default ``study.json``'s
    "rate_tolerance" if present, else 0.2. Never raises for bad or missing data: the report says what
    is missing. Returns {"markdown": Path, "html": Path, "figures": [Path, ...], "notes": [str, ...]}
    where notes are the remarks about missing or unusable data that the report shows.
    """
    out = Path(out_dir)
    if not out.is_dir():
        raise FileNotFoundError(f"study folder {out} does not exist")
    notes: list[str] = []
    study = _load_study(out, notes)
    df = _load_results(out, notes)
    if rate_tolerance is None:
        rate_tolerance = _float(study.get("rate_tolerance"), RATE_TOLERANCE)
    doc = Document(out, f"Study report: {study.get('name') or out.name}")
    ctx = _Ctx(out, study, df, float(rate_tolerance), doc)
    for n in notes:
        ctx.note(n)

    kind = study.get("kind") or _infer_kind(df)
    sections: dict[str, list[Callable[[_Ctx], None]]] = {
        "run": [_convergence, _cost, _quantities, _against_fem, _richardson, _histories, _final_state, _damage_maps],
        "patch": [_patch],
        "modes": [_modes],
    }
    _guard(_summary, ctx, kind)
    if kind not in sections:
        ctx.note(f'unknown study kind "{kind}" (known: run, patch, modes): only the summary is shown')
    for section in sections.get(kind, []):
        _guard(section, ctx)
    _guard(_failures, ctx)
    _guard(_environment, ctx)

    md, page = out / "report.md", out / "index.html"
    for path, text in ((md, doc.markdown()), (page, doc.html())):
        with atomic_path(path) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return {"markdown": md, "html": page, "figures": list(ctx.figures), "notes": list(ctx.notes)}


# ---- loading --------------------------------------------------------------------------------------

def _load_study(out: Path, notes: list[str]) -> dict[str, Any]:
    path = out / "study.json"
    if not path.is_file():
        notes.append("study.json is missing: name, norms, expected rates and environment are unknown")
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        notes.append(f"study.json could not be read ({exc})")
        return {}
    if not isinstance(data, dict):
        notes.append("study.json does not hold an object")
        return {}
    return data


def _load_results(out: Path, notes: list[str]) -> pd.DataFrame:
    path = out / "results.parquet"
    if not path.is_file():
        notes.append("results.parquet is missing: there are no runs to report")
        return pd.DataFrame()
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # noqa: BLE001 - a damaged table is reported, not raised
        notes.append(f"results.parquet could not be read ({type(exc).__name__}: {exc})")
        return pd.DataFrame()
    if "status" not in df.columns and len(df):
        notes.append('results.parquet has no "status" column: every row is treated as an ok run')
    if "label" not in df.columns and len(df):
        notes.append('results.parquet has no "label" column: all runs form one curve "run"')
    return df.reset_index(drop=True)


def _infer_kind(df: pd.DataFrame) -> str:
    if "passed" in df.columns or "l2_error" in df.columns:
        return "patch"
    if "n_spurious" in df.columns or "energy_ratio_min" in df.columns:
        return "modes"
    return "run"


def _guard(section: Callable[..., None], ctx: _Ctx, *args: Any) -> None:
    """Run one section; an unexpected error becomes a visible note instead of a crash."""
    try:
        section(ctx, *args)
    except Exception as exc:  # noqa: BLE001 - shown in the report
        name = section.__name__.strip("_")
        ctx.note(f"section {name} could not be rendered: {type(exc).__name__}: {exc}")


def _float(x: Any, default: float) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return default
    return v if math.isfinite(v) else default


def _num(df: pd.DataFrame, col: str) -> pd.Series:
    if col not in df.columns:
        return pd.Series(np.nan, index=df.index, dtype=float)
    return pd.to_numeric(df[col], errors="coerce").astype(float)


def _norms(ctx: _Ctx) -> list[str]:
    norms = ctx.study.get("norms")
    if norms is None:  # an explicit empty list means: this study measures no error norm
        norms = [n for n in _DEFAULT_NORMS if f"err_{n}" in ctx.df.columns]
    return [str(n) for n in norms]


def _levels(ctx: _Ctx) -> list[float]:
    out = []
    for v in ctx.study.get("error_levels") or []:
        f = _float(v, float("nan"))
        if f > 0:
            out.append(f)
    return out


def _curves(ok: pd.DataFrame, cols: dict[str, str], keys: pd.Series | None = None) -> dict[str, pd.DataFrame]:
    """{curve name: DataFrame with columns renamed by ``cols`` (new name -> source column)}; ``keys``:
    the curve names of ``ok``'s rows when ``ok`` is a subset (names are those of the whole study)."""
    keys = curve_key(ok) if keys is None else keys.loc[ok.index]
    out = {}
    for name in sorted(keys.unique()):
        rows = ok[keys == name]
        out[name] = pd.DataFrame({new: _num(rows, src).to_numpy() for new, src in cols.items()})
        if "loaded" in rows.columns:
            out[name]["loaded"] = rows["loaded"].fillna(False).astype(bool).to_numpy()
    return out


def _settings(ok: pd.DataFrame) -> list[tuple[str, pd.DataFrame, str]]:
    """[(setting, its rows, figure-name suffix)]: one entry per ``setting_key`` value (one with
    setting "" and suffix "" when nothing but the label tells curves apart)."""
    keys = setting_key(ok)
    names = sorted(keys.unique())
    if len(names) <= 1:
        return [("", ok, "")]
    return [(name, ok[keys == name], "_" + re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_")) for name in names]


def _usable(ctx: _Ctx, norm: str, what: str) -> bool:
    """Whether err_<norm> has a finite value in an ok run; otherwise a note says why not."""
    col = f"err_{norm}"
    if col not in ctx.df.columns:
        ctx.note(f"{what}: column {col} is missing from results.parquet (norm {norm} not computed)")
        return False
    if not np.isfinite(_num(ctx.ok, col)).any():
        ctx.note(f"{what}: {col} has no finite value in any ok run (norm {norm} not computed)")
        return False
    return True


# ---- sections -------------------------------------------------------------------------------------

def _norms_with_values(ctx: _Ctx) -> list[str]:
    """The study's norms that have a finite error in an ok run."""
    ok = ctx.ok
    return [n for n in _norms(ctx) if np.isfinite(_num(ok, f"err_{n}")).any()]


def _max_levels(ok: pd.DataFrame, col: str) -> int:
    """The most refinement levels (distinct h with a finite positive ``col``) that one curve has."""
    if ok.empty or col not in ok.columns:
        return 0
    keys, h, e = curve_key(ok), _num(ok, "h"), _num(ok, col)
    return max((n_levels(h[keys == k], e[keys == k]) for k in keys.unique()), default=0)


@dataclass(frozen=True)
class _QInfo:
    """How a quantity of interest is shown: with a relative error (``relative``) or by its value."""

    relative: bool
    reference: str  # the recorded reference(s) as text; "" when the runs' records are not there
    why: str = ""  # why no relative error is shown


def _problem_sweep(rows: pd.DataFrame) -> tuple[str, str] | None:
    """The first swept problem parameter (a ``problem.*`` column) taking more than one value in ``rows``."""
    for col in rows.columns:
        if str(col).startswith("problem.") and rows[col].astype(str).nunique() > 1:
            return str(col), ", ".join(_value(v) for v in dict.fromkeys(rows[col].tolist()))
    return None


def _quantity_info(ctx: _Ctx) -> dict[str, _QInfo]:
    """{quantity: how to show it} for every quantity with a finite value in an ok run.

    A relative error is shown only against a meaningful reference, read from the run records: not
    None (a quantity reported by its value), not 0 (the relative error would be |value|), and not one
    value shared by runs of different problems (a swept ``problem.*`` parameter with more than one
    value: then the reference is a nominal value, such as the growth factor 1 of a stable run, and
    not each run's answer). Without run records the table decides: a relative error that is finite
    and not |value| (reference 0)."""
    ok = ctx.ok
    names = sorted({c[2:-6] for c in ctx.df.columns if c.startswith("q_") and c.endswith("_value")})
    names = [q for q in names if np.isfinite(_num(ok, f"q_{q}_value")).any()]
    records = ctx.records
    ids = ok["run_id"].astype(str) if "run_id" in ok.columns else pd.Series("", index=ok.index)
    out: dict[str, _QInfo] = {}
    for q in names:
        value, rel = _num(ok, f"q_{q}_value"), _num(ok, f"q_{q}_rel_error")
        refs: dict[Any, Any] = {}
        for i, rid in ids.items():
            entry = ((records.get(rid) or {}).get("quantities") or {}).get(q)
            if isinstance(entry, dict) and np.isfinite(value.loc[i]):
                refs[i] = entry.get("reference")
        has_rel = bool(np.isfinite(rel).any())
        if not refs:  # no run records: judge on the table
            relative = has_rel and not np.allclose(rel, np.abs(value), equal_nan=True)
            out[q] = _QInfo(relative, "", "" if relative else "its reference is 0 or not recorded")
            continue
        finite = sorted({f for f in (_float(r, float("nan")) for r in refs.values() if r is not None)
                         if np.isfinite(f)})
        text = ", ".join(f"{v:g}" for v in finite)
        if not finite:
            out[q] = _QInfo(False, "none", "no reference (reported by its value)")
        elif all(v == 0 for v in finite):
            out[q] = _QInfo(False, text, "reference 0 (a relative error would repeat |value|)")
        elif len(finite) == 1 and (sweep := _problem_sweep(ok.loc[list(refs)])) is not None:
            out[q] = _QInfo(False, text, f"reference {text} for every {sweep[0]} ({sweep[1]}): a nominal value, "
                                         "not each run's answer")
        else:
            out[q] = _QInfo(has_rel, text, "" if has_rel else "no relative error recorded")
    return out


def _measures(ctx: _Ctx) -> list[tuple[str, str]]:
    """(name, column) of every error with a finite value in an ok run: the study's norms (err_<norm>),
    then the quantities with a meaningful reference (q_<name>_rel_error)."""
    out = [(n, f"err_{n}") for n in _norms_with_values(ctx)]
    return out + [(q, f"q_{q}_rel_error") for q, info in _quantity_info(ctx).items() if info.relative]


def _timed_measures(ctx: _Ctx) -> list[tuple[str, str]]:
    """The errors a time-to-reach table can interpolate: error levels given, runs timed, >= 2 levels."""
    if not _levels(ctx) or not (_num(ctx.ok, "t_total") > 0).any():
        return []
    return [(n, c) for n, c in _measures(ctx) if _max_levels(ctx.ok, c) >= 2]


def _summary(ctx: _Ctx, kind: str) -> None:
    doc, df, study = ctx.doc, ctx.df, ctx.study
    doc.heading("Summary")
    if study.get("description"):
        doc.para(str(study["description"]))
    n_ok = len(ctx.ok)
    n_bad = len(df) - n_ok
    curves = sorted(curve_key(ctx.ok).unique()) if n_ok else []
    rows = [["kind", kind], ["runs", fmt_int(len(df))], ["ok", fmt_int(n_ok)], ["failed / not ok", fmt_int(n_bad)],
            ["curves (labels)", ", ".join(curves) or "-"]]
    if kind == "run" and _norms_with_values(ctx):  # norms and levels only where a section uses them
        rows.append(["fitted norms", ", ".join(_norms_with_values(ctx))])
    if kind == "run" and _timed_measures(ctx):
        rows.append(["error levels", ", ".join(fmt(v) for v in _levels(ctx))])
    for col in study.get("swept") or []:
        if col in df.columns:
            vals = list(dict.fromkeys(df[col].tolist()))
            rows.append([f"swept: {col}", ", ".join(_value(v) for v in vals)])
        else:
            rows.append([f"swept: {col}", "(column missing from results.parquet)"])
    doc.table(["item", "value"], rows)
    if len(df) and n_ok == 0:
        ctx.note("no run finished ok: only the failures are listed below")


def _convergence(ctx: _Ctx) -> None:
    """Section: error vs h and vs n_dof per norm, and the rates table (fitted vs expected); absent when
    the study measures no error norm (its results are then its quantities)."""
    doc = ctx.doc
    if not _norms_with_values(ctx):
        return
    ok = ctx.ok
    if not np.isfinite(_num(ok, "h")).any():
        ctx.note('column "h" is missing or empty: convergence rates cannot be fitted')
        return
    norms = [n for n in _norms(ctx) if _usable(ctx, n, "convergence")]
    if not any(_max_levels(ok, f"err_{n}") >= 2 for n in norms):
        ctx.note("every label has a single refinement level: no convergence to show (a slope needs >= 2 levels)")
        return
    doc.heading("Convergence")
    doc.para("Relative errors of the ok runs, one line per label. The fitted slope is np.polyfit of log error on "
             "log h over all of a label's runs (and over its three finest levels); dashed triangles show the "
             "expected slope where the study gives one.")
    colour = ctx.colour()
    expected_rates = ctx.study.get("expected_rates") or {}
    for norm in norms:
        curves = _curves(ok, {"h": "h", "n_dof": "n_dof", "err": f"err_{norm}"})
        curves = {k: v for k, v in curves.items() if np.isfinite(v["err"]).any()}
        expected = {}
        for name in curves:
            label = str(ok.loc[curve_key(ok) == name, "label"].iloc[0]) if "label" in ok.columns else name
            rate = (expected_rates.get(label) or {}).get(norm)
            if rate is not None:
                expected[name] = _float(rate, float("nan"))
        path = figs.convergence_figure(curves, norm, expected, ctx.figdir / f"convergence_{norm}.png", colour)
        ctx.figure(path, f"{norm} error against node spacing h (left) and n_dof (right), fitted slopes in the legend")

    doc.heading("Convergence rates", 3)
    asymptotic = ctx.study.get("asymptotic") or {}
    table = rates_table(ok, norms, expected_rates, ctx.tolerance, asymptotic)
    if table.empty:
        doc.para("No label has a finite error in a fitted norm.")
        return
    doc.para(f"PASS when |fitted - expected| <= {ctx.tolerance:g}, fitted over the judged range: the levels "
             "where the study states the rate holds (h <= h_max), else the three finest levels (all levels "
             'where there are fewer); "-" = no expected rate given; "n/a" = expected rate given but fewer '
             'than 2 levels; "pre-asymptotic" = fewer than 2 levels in the stated range (the reason follows '
             "the table). A FAIL in the stated range stays FAIL.")
    rows = []
    for _, r in table.iterrows():
        fitted = fmt_rate(r["fitted"]) if np.isfinite(r["fitted"]) else "needs >= 2 levels"
        fitted3 = fmt_rate(r["fitted_finest3"]) if np.isfinite(r["fitted_finest3"]) else "-"
        judged = fmt_rate(r["fitted_range"]) if np.isfinite(r["fitted_range"]) else (
            fitted3 if r["range"] == "3 finest" else ("-" if r["range"].startswith("h <=") else fitted))
        rows.append([r["curve"], r["norm"], fmt_int(r["levels"]), fmt(r["h_min"]), fmt(r["err_finest"]), fitted,
                     fitted3, r["range"], judged, fmt_rate(r["expected"]), r["result"]])
    doc.table(["label", "norm", "levels", "finest h", "error at finest h", "fitted rate (all)", "rate (3 finest)",
               "judged range", "rate (judged)", "expected", "result"], rows)
    for (label, norm), reason in {(r["label"], r["norm"]): r["reason"] for _, r in table.iterrows()
                                  if r["result"] == "pre-asymptotic"}.items():
        doc.para(f"{label} {norm}: pre-asymptotic at these levels. {reason}")
    for label, per_norm in asymptotic.items():
        for norm, stated in (per_norm or {}).items():
            if any((table["label"] == label) & (table["norm"] == norm) & (table["result"] != "pre-asymptotic")):
                doc.para(f"{label} {norm}: judged for h <= {float(stated['h_max']):g} only. {stated.get('reason', '')}")
    single = sorted(set(table.loc[table["levels"] < 2, "curve"]))
    if single:
        ctx.note(f"{', '.join(single)}: a single refinement level, no slope (needs >= 2 levels)")
    labels = set(ok["label"].astype(str)) if "label" in ok.columns else set()
    unknown = sorted(set(map(str, expected_rates)) - labels)
    if unknown:
        ctx.note(f"expected_rates names labels with no ok run: {', '.join(unknown)}")


def _cost(ctx: _Ctx) -> None:
    """Section: error vs time with the Pareto front, time to reach each error level, time per phase;
    "Cost" (the time per phase only) when the study measures no error."""
    doc = ctx.doc
    ok = ctx.ok
    if ok.empty:
        return
    if not (_num(ok, "t_total") > 0).any():
        ctx.note('column "t_total" is missing or empty: the cost of accuracy cannot be shown')
        return
    doc.heading("Cost of accuracy" if _measures(ctx) else "Cost")
    tc = cost_column(ok)
    what = ("solution time t_solution (nodes, shape functions, integration, assembly, solve, effects; "
            "without error norms, quantities, output and compilation)" if tc == "t_solution" else
            "total time per run t_total (this table has no t_solution: it includes the verification)")
    doc.para(f"Cost is the {what}, in seconds.")
    _timing_note(ctx, ok)
    settings = _settings(ok)
    all_keys = curve_key(ok)
    if len(settings) > 1:
        doc.para("The study mixes settings (" + "; ".join(s for s, _, _ in settings) + "): times are compared "
                 "within one setting only, so each has its own headline, figures and Pareto front.")
    measured = [n for n in _norms(ctx) if f"err_{n}" in ok.columns and np.isfinite(_num(ok, f"err_{n}")).any()]
    for setting, sub, suffix in settings:
        _memory_cost(ctx, measured, _levels(ctx), ctx.colour(), sub, suffix, setting, all_keys)
    if tc == "t_solution" and (_num(ok, "t_verify") > 0).any():
        doc.para("What verifying costs, per label at its finest run (t_verify: error norms, quantities, output "
                 "fields), next to what the solution costs:")
        fin = finest_rows(ok)
        doc.table(["label", "n_dof", "t_solution [s]", "t_verify [s]", "t_compile [s]"],
                  [[str(fin.loc[i, "curve"]), fmt_int(fin.loc[i, "n_dof"]), fmt(fin.loc[i, "t_solution"]),
                    fmt(fin.loc[i, "t_verify"]), fmt(fin.loc[i].get("t_compile", np.nan))] for i in fin.index])
    colour = ctx.colour()
    norms = [n for n in _norms(ctx) if f"err_{n}" in ok.columns and np.isfinite(_num(ok, f"err_{n}")).any()]
    for setting, sub, suffix in settings:
        keys = all_keys.loc[sub.index]
        where = f" ({setting})" if setting else ""
        for norm in norms:
            curves = _curves(sub, {"t_total": tc, "err": f"err_{norm}", "h": "h"}, all_keys)
            path = figs.cost_figure(curves, norm, ctx.figdir / f"cost_{norm}{suffix}.png", colour,
                                    xlabel=f"{tc} [s]", title=setting)
            ctx.figure(path, f"{norm} error against {tc}{where}; ringed points form the Pareto front")
            t, e = _num(sub, tc).to_numpy(), _num(sub, f"err_{norm}").to_numpy()
            front = pareto_front(t, e)
            if front.any():
                idx = np.flatnonzero(front)
                idx = idx[np.argsort(t[idx])]
                doc.para(f"Pareto front ({norm}{', ' + setting if setting else ''}): the runs no other run of "
                         "this setting beats in both time and error.")
                doc.table(["label", "h", "n_dof", f"{tc} [s]", f"error ({norm})"],
                          [[keys.iloc[i], fmt(_num(sub, "h").iloc[i]), fmt_int(_num(sub, "n_dof").iloc[i]), fmt(t[i]),
                            fmt(e[i])] for i in idx])

    levels, timed = _levels(ctx), _timed_measures(ctx)
    if timed:
        doc.heading("Time to reach an error level", 3)
        frame = ok.assign(**{f"err_m{k}": _num(ok, col) for k, (_, col) in enumerate(timed)})
        table = cost_table(frame, [f"m{k}" for k in range(len(timed))], levels)
        doc.para(f"Seconds ({tc}) each label needs to reach the error level (a norm's relative error, or a "
                 "quantity's relative error against its reference), interpolated linearly in "
                 "log t against log error between neighbouring runs of its own curve. \"not reached\": "
                 "its finest run is still above the level; \"above range\": its cheapest run is already "
                 "below the level (that run's time is an upper bound).")
        rows = []
        for _, r in table.iterrows():
            row = [r["curve"], timed[int(r["norm"][1:])][0], f"{fmt(r['err_min'])} .. {fmt(r['err_max'])}"]
            for lv in levels:
                v = r[repr(lv)]
                if np.isfinite(v):
                    row.append(fmt(v))
                elif r[f"above_{lv!r}"]:
                    row.append(f"above range (<= {fmt(r['t_min'])})")
                else:
                    row.append("not reached")
            rows.append(row)
        doc.table(["label", "norm or quantity", "error range", *[f"t to {fmt(lv)} [s]" for lv in levels]], rows)

    _time_and_memory(ctx)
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


def _memory_cost(ctx: _Ctx, norms: list[str], levels: list[float], colour, rows: pd.DataFrame | None = None,
                 suffix: str = "", setting: str = "", keys: pd.Series | None = None) -> None:
    """Sub-sections where the runs recorded their memory: the headline (time and memory each label
    needs to reach each error level in the first norm, with the ratio to the fastest label of the
    same setting), error against memory, and the memory to reach each level (interpolated as the
    time is). ``rows``: the ok runs of one setting (``setting_key``), figures suffixed ``suffix``."""
    ok = with_memory(ctx.ok if rows is None else rows)
    mem = _num(ok, MEMORY_COLUMN)
    if not norms or not (np.isfinite(mem) & (mem > 0)).any():
        return
    doc, tc = ctx.doc, cost_column(ok)
    norm = norms[0]
    where = f" ({setting})" if setting else ""
    if levels:
        times = cost_table(ok, [norm], levels, keys=keys)
        memory = cost_table(ok, [norm], levels, cost=MEMORY_COLUMN, keys=keys)
        if len(times):
            doc.heading(f"Headline: what each accuracy costs{where}", 3)
            doc.para(f"For each label, the {tc} [s] and the memory its run added to the process [MB] needed "
                     f"to reach each relative {norm} error, interpolated along its own curve (log-log between "
                     "neighbouring levels), and the time over the fastest label's at that level"
                     f"{' in this setting' if setting else ''}. \"-\": not reached (finest run above it) or above "
                     "the range (cheapest run already below it).")
            fastest = {lv: np.nanmin(times[repr(lv)].to_numpy(float)) if np.isfinite(times[repr(lv)]).any()
                       else np.nan for lv in levels}
            mem_by = memory.set_index("curve") if len(memory) else None
            table_rows = []
            for _, r in times.iterrows():
                row = [r["curve"]]
                for lv in levels:
                    t = float(r[repr(lv)])
                    m = float(mem_by.loc[r["curve"], repr(lv)]) if mem_by is not None and r["curve"] in mem_by.index \
                        else float("nan")
                    ratio = t / fastest[lv] if np.isfinite(t) and fastest[lv] > 0 else float("nan")
                    row += [fmt(t) if np.isfinite(t) else "-", f"{ratio:.2f}" if np.isfinite(ratio) else "-",
                            fmt(m) if np.isfinite(m) else "-"]
                table_rows.append(row)
            doc.table(["label", *[h for lv in levels for h in (f"{tc} to {fmt(lv)} [s]", "x fastest",
                                                               f"memory to {fmt(lv)} [MB]")]], table_rows)
    for n in norms:
        curves = _curves(ok, {"t_total": MEMORY_COLUMN, "err": f"err_{n}", "h": "h"}, keys)
        if not any(len(d[(d["t_total"] > 0) & (d["err"] > 0)]) for d in curves.values()):
            continue
        path = figs.cost_figure(curves, n, ctx.figdir / f"memory_{n}{suffix}.png", colour,
                                xlabel="memory added by the run [MB] (peak resident set minus its start)",
                                title=setting)
        ctx.figure(path, f"{n} error against the memory each run added{where}; ringed points form the Pareto front")


def _timing_note(ctx: _Ctx, ok: pd.DataFrame) -> None:
    """How the times were taken: repeats and their spread, and the runs measured while the 1-minute
    load average exceeded the machine's cores (crossed in the cost figures)."""
    repeat = _num(ok, "repeat")
    if np.isfinite(repeat).any() and np.nanmax(repeat) > 1:
        spread = _num(ok, "t_solution_spread")
        spread = spread[np.isfinite(spread)]
        text = (f"Each solution was timed {int(np.nanmax(repeat))} times after an untimed warm-up; t_solution is "
                "the minimum.")
        if spread.size:
            text += (f" The spread (max - min) / min over the repeats is {np.median(spread):.1%} in the median run "
                     f"and {np.max(spread):.1%} at most.")
        ctx.doc.para(text)
    if "loaded" in ok.columns:
        loaded = ok["loaded"].fillna(False).astype(bool)
        load = np.fmax(_num(ok, "load_start"), _num(ok, "load_end"))
        if np.isfinite(load).any():
            text = (f"1-minute load average during the runs: {np.nanmin(load):.2f} to {np.nanmax(load):.2f} "
                    "(the study's own workers included). ")
            if loaded.any():
                names = [f"{n} h={fmt(h)}" for n, h in zip(curve_key(ok)[loaded], _num(ok[loaded], "h"), strict=True)]
                more = f" and {len(names) - 8} more" if len(names) > 8 else ""
                text += (f"{int(loaded.sum())} of {len(ok)} runs were measured while it exceeded the cores; they are "
                         "crossed in the cost figures and their times are upper bounds: "
                         + ", ".join(names[:8]) + more + ".")
            else:
                text += "No run was measured while it exceeded the cores."
            ctx.doc.para(text)


def _time_and_memory(ctx: _Ctx) -> None:
    """Sub-section: time and peak memory of every run (each label's finest in a large study), where
    the records carry the peak resident set (``peak_rss_mb``; ``rss_start_mb`` is what the process
    held when the run began, so the run added at most the difference)."""
    ok = ctx.ok
    if "peak_rss_mb" not in ok.columns or not np.isfinite(_num(ok, "peak_rss_mb")).any():
        return
    every = len(ok) <= 40
    rows = ok.assign(curve=curve_key(ok)).sort_values(["curve", "h"], ascending=[True, False]) if every \
        else finest_rows(ok)
    tc = cost_column(ok)
    ctx.doc.heading("Time and memory per run", 3)
    ctx.doc.para(f"{tc} and the peak resident memory of the process while the run was in it (MB), of "
                 + ("every run" if every else "each label's finest run")
                 + "; 'added' is the peak minus what the process held when the run began (the interpreter "
                 "and loaded libraries).")
    ctx.doc.table(["label", "h", "n_nodes", "n_dof", f"{tc} [s]", "peak memory [MB]", "added [MB]"],
                  [[str(r["curve"]), fmt(_float(r.get("h"), float("nan"))), fmt_int(r.get("n_nodes")),
                    fmt_int(r.get("n_dof")), fmt(_float(r.get(tc), float("nan"))),
                    fmt_int(_float(r.get("peak_rss_mb"), float("nan"))),
                    fmt_int(_float(r.get("peak_rss_mb"), float("nan")) - _float(r.get("rss_start_mb"), float("nan")))]
                   for _, r in rows.iterrows()])


def _against_fem(ctx: _Ctx) -> None:
    """Section: every label's quantities against the scikit-fem reference run at the same h, where the
    study runs exactly one FEM curve next to other methods: (q - q_fem) / |q_fem| in percent. The
    question a verification study asks of a meshfree method: how far from the reference on the same
    problem and resolution (the Taylor bar's L_f and R_f, the SPH plate's period)."""
    ok = ctx.ok
    info = _quantity_info(ctx)
    if ok.empty or not info or "method" not in ok.columns or "h" not in ok.columns:
        return
    keys = curve_key(ok)
    fem_curves = sorted(set(keys[ok["method"].astype(str) == "fem"]))
    others = sorted(set(keys[ok["method"].astype(str) != "fem"]))
    if len(fem_curves) != 1 or not others:
        return
    ref_rows = ok[keys == fem_curves[0]]
    # quantities with a meaningful reference only (not balances around 0, not indicators without one)
    names = [q for q in info if info[q].relative and f"q_{q}_value" in ok.columns
             and np.isfinite(_num(ref_rows, f"q_{q}_value")).any()]
    if not names:
        return
    ctx.doc.heading(f"Against the FEM reference ({fem_curves[0]}) at the same h", 3)
    ctx.doc.para(f"(q - q_ref) / |q_ref| in percent, q_ref the value of {fem_curves[0]} at the same nodal spacing; "
                 "every level where both ran.")
    ref = {float(h): r for h, r in zip(_num(ref_rows, "h"), ref_rows.to_dict("records"), strict=True)}
    rows = []
    for name in others:
        sub = ok[keys == name]
        for h, r in sorted(zip(_num(sub, "h"), sub.to_dict("records"), strict=True), key=lambda t: -t[0]):
            base = ref.get(float(h))
            if base is None:
                continue
            row = [name, fmt(h)]
            for q in names:
                v, b = _float(r.get(f"q_{q}_value"), float("nan")), _float(base.get(f"q_{q}_value"), float("nan"))
                row.append(f"{100 * (v - b) / abs(b):+.2f} %" if np.isfinite(v) and np.isfinite(b) and b != 0 else "-")
            rows.append(row)
    if rows:
        ctx.doc.table(["label", "h", *names], rows)


def _quantities(ctx: _Ctx) -> None:
    """Section: quantities of interest (q_<name>_value, and q_<name>_rel_error where the reference is
    meaningful: see ``_quantity_info``) of every run, or of each label's finest run in a large study."""
    info = _quantity_info(ctx)
    if not info or ctx.ok.empty:
        return
    names = list(info)
    ctx.doc.heading("Quantities of interest")
    every = len(ctx.ok) <= 40  # small studies: every run; larger ones: each label's finest
    fin = ctx.ok.assign(_k=curve_key(ctx.ok)).sort_values(["_k", "h"]).assign(curve=lambda d: d["_k"]) \
        if every else finest_rows(ctx.ok)
    relative = {q: info[q].relative for q in names}
    headers = ["label", "h"]
    for q in names:
        headers += [f"{q}", f"{q} rel. error"] if relative[q] else [q]
    rows = []
    for _, r in fin.iterrows():
        row = [r["curve"], fmt(_float(r.get("h"), float("nan")))]
        for q in names:
            row.append(fmt(_float(r.get(f"q_{q}_value"), float("nan"))))
            if relative[q]:
                row.append(fmt(_float(r.get(f"q_{q}_rel_error"), float("nan"))))
        rows.append(row)
    which = "of every run." if every else "at each label's finest run."
    ctx.doc.para(("Value and relative error against the reference " if any(relative.values()) else "Value ") + which)
    ctx.doc.table(headers, rows)
    refs = [[q, info[q].reference] for q in names if relative[q] and info[q].reference]
    if refs:
        ctx.doc.table(["quantity", "reference"], refs)
    reasons: dict[str, list[str]] = {}
    for q in names:
        if not relative[q]:
            reasons.setdefault(info[q].why, []).append(q)
    for why, qs in reasons.items():
        ctx.doc.para(f"{', '.join(qs)}: {why}; shown by value only.")
    colour = ctx.colour()
    for q in (q for q in names if relative[q]):
        col = f"q_{q}_rel_error"
        curves = _curves(ctx.ok, {"h": "h", "n_dof": "n_dof", "err": col})
        curves = {k: v for k, v in curves.items() if (np.isfinite(v["err"]) & (v["err"] > 0)).sum() >= 2}
        if not curves:
            continue
        path = figs.convergence_figure(curves, q, {}, ctx.figdir / f"quantity_{q}.png", colour)
        ctx.figure(path, f"relative error of {q} against its reference, by h (left) and n_dof (right), "
                         "fitted slopes in the legend")
        if (_num(ctx.ok, "t_total") > 0).any():
            tc = cost_column(ctx.ok)
            timed = _curves(ctx.ok, {"t_total": tc, "err": col, "h": "h"})
            timed = {k: v for k, v in timed.items() if k in curves}
            path = figs.cost_figure(timed, q, ctx.figdir / f"cost_{q}.png", colour, xlabel=f"{tc} [s]")
            ctx.figure(path, f"relative error of {q} against {tc}; ringed points form the Pareto front")


def richardson(h: Sequence[float], q: Sequence[float]) -> tuple[float, float]:
    """Observed order p and extrapolated value q_inf from the three finest levels of a quantity
    (h1 > h2 > h3 with a constant ratio r = h1/h2 = h2/h3; Roache 1998, sec. 5.4):

        p = ln(|q1 - q2| / |q2 - q3|) / ln r,     q_inf = q3 + (q3 - q2) / (r^p - 1)

    Returns (nan, nan) when the levels are not in constant ratio (within 1 %), the differences do
    not shrink monotonically (oscillating or stagnant convergence) or a difference is zero."""
    h, q = np.asarray(h, float), np.asarray(q, float)
    if len(h) < 3 or not np.all(np.isfinite(q[-3:])):
        return math.nan, math.nan
    (h1, h2, h3), (q1, q2, q3) = h[-3:], q[-3:]
    r = h1 / h2
    if not (r > 1.0 and abs(h2 / h3 / r - 1.0) < 0.01):
        return math.nan, math.nan
    d12, d23 = q1 - q2, q2 - q3
    if d12 == 0.0 or d23 == 0.0 or np.sign(d12) != np.sign(d23) or abs(d23) >= abs(d12):
        return math.nan, math.nan
    p = math.log(abs(d12) / abs(d23)) / math.log(r)
    return p, q3 + (q3 - q2) / (r**p - 1.0)


def _richardson(ctx: _Ctx) -> None:
    """Section: each quantity's values under refinement with its observed order and Richardson
    extrapolation (``richardson``), per label with at least three levels in constant ratio."""
    info = _quantity_info(ctx)
    if not info or ctx.ok.empty:
        return
    ok = ctx.ok.assign(_k=curve_key(ctx.ok))
    rows = []
    for q in info:
        col = f"q_{q}_value"
        if col not in ok:
            continue
        for key, g in ok.groupby("_k", sort=True):
            g = g.sort_values("h", ascending=False)
            vals = _num(g, col)
            if vals.notna().sum() < 3:
                continue
            p, q_inf = richardson(g["h"].to_numpy(float), vals.to_numpy(float))
            rows.append([q, key, " / ".join(f"{v:.5g}" for v in vals), f"{p:.2f}" if math.isfinite(p) else "-",
                         f"{q_inf:.5g}" if math.isfinite(q_inf) else "- (no monotone convergence)"])
    if not rows:
        return
    ctx.doc.heading("Observed order and extrapolated values")
    ctx.doc.para("Each quantity from the coarsest to the finest level, the order p observed on the three finest "
                 "and the Richardson extrapolation q3 + (q3 - q2) / (r^p - 1) (Roache 1998); '-' where the "
                 "differences do not shrink monotonically.")
    ctx.doc.table(["quantity", "label", "values (coarse to fine)", "observed order", "extrapolated"], rows)


def _case_name(r: pd.Series) -> str:
    parts = [str(r.get("method", "")), str(r.get("integration", "")) if _present(r.get("integration")) else "",
             f"order {r.get('order')}" if _present(r.get("order")) else "",
             str(r.get("cells")) if _present(r.get("cells")) else ""]
    return " ".join(p for p in parts if p) or str(r.get("label", "case"))


def _present(v: Any) -> bool:
    if v is None:
        return False
    try:
        return not (isinstance(v, float) and math.isnan(v)) and not pd.isna(v)
    except (TypeError, ValueError):
        return True


def _passed(v: Any) -> bool | None:
    if not _present(v):
        return None
    if isinstance(v, str):
        return v.strip().lower() in ("true", "1", "yes", "pass")
    return bool(v)


def _patch(ctx: _Ctx) -> None:
    """Section: patch-test table (every case, PASS/FAIL) and the L2 error bar chart."""
    doc, df = ctx.doc, ctx.df
    doc.heading("Patch tests")
    if df.empty:
        doc.para("No patch-test rows.")
        return
    for col in ("integration", "order", "nodes", "max_error", "l2_error", "passed"):
        if col not in df.columns:
            ctx.note(f'patch tests: column "{col}" is missing from results.parquet')
    status = df["status"].astype(str) if "status" in df.columns else pd.Series("ok", index=df.index)
    rows, n_pass, n_ok = [], 0, 0
    for i, r in df.iterrows():
        if status.loc[i] != "ok":
            result = f"run {status.loc[i]}"
        else:
            n_ok += 1
            passed = _passed(r.get("passed"))
            if passed is None:  # no passed flag: judge on the errors against the threshold
                errs = [_float(r.get(c), float("nan")) for c in ("max_error", "l2_error")]
                finite = [e for e in errs if np.isfinite(e)]
                passed = bool(finite) and all(e < PATCH_TOL for e in finite)
            n_pass += passed
            result = "PASS" if passed else "FAIL"
        rows.append([_value(r.get("problem")), _value(r.get("method")), _value(r.get("integration")),
                     _value(r.get("order")), _value(r.get("cells")), _value(r.get("nodes")),
                     fmt(_float(r.get("max_error"), float("nan"))), fmt(_float(r.get("l2_error"), float("nan"))),
                     result])
    doc.para(f"{n_pass} of {n_ok} completed cases pass (relative errors below {PATCH_TOL:.0e}); "
             f"{len(df) - n_ok} runs did not complete.")
    doc.table(["problem", "method", "integration", "order", "cells", "nodes", "max_error", "l2_error", "result"], rows)
    ok = ctx.ok
    if ok.empty or not np.isfinite(_num(ok, "l2_error")).any():
        ctx.note("patch tests: no finite l2_error in an ok run, no bar chart")
        return
    bars = pd.DataFrame({"nodes": ok["nodes"].astype(str) if "nodes" in ok.columns else "nodes",
                         "case": [_case_name(r) for _, r in ok.iterrows()],
                         "l2_error": _num(ok, "l2_error").to_numpy()})
    path = figs.patch_figure(bars, ctx.figdir / "patch_l2.png", PATCH_TOL)
    ctx.figure(path, f"relative L2 error per patch-test case grouped by node set; pass line at {PATCH_TOL:.0e}")


def _modes(ctx: _Ctx) -> None:
    """Section: zero-energy mode counts, energy_ratio_min vs h with slopes, and the mode pictures."""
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
    order = pd.DataFrame({"k": keys.to_numpy(), "h": -_num(ok, "h").fillna(-np.inf).to_numpy()}, index=ok.index)
    order = order.sort_values(["k", "h"], kind="stable").index
    rows = [[keys.loc[i], fmt(_num(ok, "h").loc[i]), fmt_int(_num(ok, "n_dof").loc[i]),
             fmt_int(_num(ok, "n_zero").loc[i]), fmt_int(_num(ok, "n_rigid").loc[i]),
             fmt_int(_num(ok, "n_spurious").loc[i]), fmt(_num(ok, "energy_ratio_min").loc[i]),
             fmt(_num(ok, "energy_ratio_max").loc[i])] for i in order]
    doc.para("Zero eigenvalues of the stiffness matrix: rigid-body modes are expected, any other zero "
             "(spurious) mode means an unstable discretisation. energy_ratio_min is the smallest non-rigid "
             "energy ratio.")
    doc.table(["label", "h", "n_dof", "n_zero", "n_rigid", "n_spurious", "energy_ratio_min", "energy_ratio_max"], rows)
    spurious = sorted({keys.loc[i] for i in ok.index if _num(ok, "n_spurious").loc[i] > 0})
    if spurious:
        doc.para(f"Spurious zero-energy modes found for: {', '.join(spurious)}.")

    if np.isfinite(_num(ok, "energy_ratio_min")).any() and np.isfinite(_num(ok, "h")).any():
        curves = _curves(ok, {"h": "h", "energy_ratio_min": "energy_ratio_min"})
        path = figs.modes_figure(curves, ctx.figdir / "modes_energy_ratio.png", ctx.colour())
        ctx.figure(path, "energy_ratio_min against h, fitted slope in the legend (falling = spurious low-energy modes)")
        slope_rows = []
        for name, d in curves.items():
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
            caption = (f"{keys.loc[i]}, h = {fmt(_num(ok, 'h').loc[i])}: lowest non-rigid mode, energy_ratio_min = "
                       f"{fmt(_num(ok, 'energy_ratio_min').loc[i])}")
            (ctx.figure if drawn else doc.figure)(path, caption)
    if missing:
        ctx.note(f"mode pictures listed but not found: {', '.join(dict.fromkeys(missing))}")
    if not pictures:
        ctx.note("modes: no lowest-mode picture in the run folders (runs/<run_id>/lowest_mode.png) and no mode "
                 'vector in the records (result.json "lowest_mode" and "nodes"): the report draws none, it does '
                 "not solve (meshverify modes SCENE --out DIR draws one)")


def _mode_pictures(ctx: _Ctx, order: pd.Index) -> tuple[list[tuple[Any, Path, bool]], list[str]]:
    """[(row, picture, drawn here)] for each ok modes run in ``order`` and the listed pictures not found.
    A run's picture is its mode_png, else runs/<run_id>/lowest_mode.png, else drawn (``plot_mode``,
    into figures/) from a record that kept the mode vector ("lowest_mode" and "nodes")."""
    ok = ctx.ok
    pictures, missing = [], []
    for i in order:
        rel = ok.loc[i, "mode_png"] if "mode_png" in ok.columns else None
        run_id = str(ok.loc[i, "run_id"]) if "run_id" in ok.columns else ""
        path: Path | None = None
        if _present(rel) and str(rel):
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
            from .modes import plot_mode

            name = re.sub(r"[^A-Za-z0-9_.-]+", "_", run_id)
            pictures.append((i, plot_mode(record, ctx.figdir / f"mode_{name}.png"), True))
    return pictures, missing


def _failures(ctx: _Ctx) -> None:
    """Section: every run whose status is not "ok", with its error message."""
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
        rows.append([str(r.get("run_id", "-"))[:12], _value(r.get("label")), _value(r.get("problem")),
                     _value(r.get("method")), *[_value(r.get(c)) for c in swept], _value(r.get("status")),
                     _value(r.get("error")) if _present(r.get("error")) else "(no message recorded)"])
    doc.table(["run_id", "label", "problem", "method", *swept, "status", "error"], rows)


def _histories(ctx: _Ctx) -> None:
    """Section (explicit runs): what each run recorded in time (result.json "history": ``t``, the
    energies and the problem's probes). One figure per probe (tip displacement, rms deviation, ...),
    one line per run, on a log axis when the probe is positive and spans a decade or more (growth);
    and the energies of each label's finest run. Absent when no ok run recorded a history."""
    ok = ctx.ok
    if ok.empty or "run_id" not in ok.columns:
        return
    keys, hs = curve_key(ok), _num(ok, "h")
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
        name = re.sub(r"[^A-Za-z0-9_.-]+", "_", probe)
        ref_curve = next((c for c in panels if c.startswith("fem")), None)  # the FEM reference's transient
        reference = None
        if ref_curve is not None and len(panels) > 1:
            _, t_ref, y_ref = panels[ref_curve][-1]  # its finest run
            reference = (f"{ref_curve} {panels[ref_curve][-1][0]} (reference)", t_ref, y_ref)
        path = figs.probe_figure(panels, probe, ctx.figdir / f"history_{name}.png", colour, log=log,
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


def _series(history: dict[str, Any], key: str) -> np.ndarray | None:
    try:
        return np.asarray(history[key], dtype=float)
    except (KeyError, TypeError, ValueError):
        return None


def _damage_maps(ctx: _Ctx) -> None:
    """Section (fracture runs): the damage map each run drew (runs/<run_id>/damage.png: the share of
    broken bonds per particle), of every run in a small study, else of each label's finest run."""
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
        ctx.doc.figure(path, f"{r['curve']}, h = {fmt(_float(r.get('h'), float('nan')))}: damage")


def _final_state(ctx: _Ctx) -> None:
    """Section (explicit runs with a displacement field): each curve's finest run in its final state,
    side by side, coloured by the field that matters (equivalent plastic strain, else von Mises
    stress, else |u|), and the deformed outline (largest first coordinate per height), read from each
    run's fields.vtu. Absent when no run wrote one or the runs are static."""
    ok = ctx.ok
    if ok.empty or "run_id" not in ok.columns or not (ctx.out / "runs").is_dir():
        return
    fin = finest_rows(ok)
    states = {}
    for i in fin.index:
        path = ctx.out / "runs" / str(fin.loc[i, "run_id"]) / "fields.vtu"
        record = ctx.out / "runs" / str(fin.loc[i, "run_id"]) / "result.json"
        if not path.is_file() or not record.is_file() or "dynamics" not in json.loads(record.read_text()):
            continue
        import meshio

        mesh = meshio.read(path)
        states[str(fin.loc[i, "curve"])] = (mesh.points[:, :2], mesh.point_data)
    if not states:
        return
    ctx.doc.heading("Final state")
    path = figs.final_state_figure(states, ctx.figdir / "final_state.png")
    ctx.figure(path, "each label's finest run at the end time: nodes or particles at X + u, coloured by the "
                     "equivalent plastic strain (else von Mises stress, else |u|); right: the deformed outline, "
                     "the largest first coordinate (x or r) in each height band")


def _environment(ctx: _Ctx) -> None:
    """Section: where and how the study ran (from study.json) and the versions in the results."""
    doc, study = ctx.doc, ctx.study
    doc.heading("Environment")
    env = study.get("environment") or {}
    rows = [["created", _value(study.get("created"))], ["python", _value(env.get("python"))],
            ["machine", _value(env.get("machine"))]]
    if "cpus" in env:
        rows.append(["cpus", _value(env.get("cpus"))])
    if "version" in ctx.df.columns:
        rows.append(["meshverify version(s) in results",
                     ", ".join(str(v) for v in dict.fromkeys(ctx.df["version"].dropna().tolist())) or "-"])
    if "code" in ctx.df.columns:
        codes = list(dict.fromkeys(ctx.df["code"].dropna().tolist()))
        rows.append(["code fingerprint(s) of the runs (`meshverify report --check` compares them with the "
                     "installed code)", ", ".join(str(c) for c in codes) or "-"])
    doc.table(["item", "value"], rows)
    if study.get("command"):
        doc.para("Command line:")
        doc.code(str(study["command"]))
    packages = env.get("packages") or {}
    if packages:
        doc.table(["package", "version"], [[str(k), str(v)] for k, v in sorted(packages.items())])
    elif study:
        doc.para("study.json lists no package versions.")


def _value(v: Any) -> str:
    """A table cell for a raw value: numbers in scientific notation, integers as such, None as "-"."""
    if not _present(v):
        return "-"
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        return str(int(v)) if float(v).is_integer() and abs(v) < 1e6 else fmt(v)
    return str(v)
