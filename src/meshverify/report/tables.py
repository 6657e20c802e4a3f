"""What several report sections read off the study table: columns as numbers, the curves, the norms,
the error levels, the quantities and how to show them, table cells, and which runs are a reference.

Every function here reads a :class:`~meshverify.report.context.ReportContext` or a results table and
writes nothing but the notes that say why a column cannot be used.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ..errors import SceneError
from ..methods import get_method
from .analysis import curve_key, n_levels, setting_key
from .context import ReportContext
from .document import fmt

__all__ = [
    "MEMORY_FLOOR_MB",
    "QuantityInfo",
    "as_float",
    "curves",
    "file_stem",
    "has_times",
    "is_reference",
    "levels",
    "level_count",
    "max_levels",
    "measured_memory",
    "measures",
    "norms",
    "norms_with_values",
    "num",
    "present",
    "quantity_info",
    "settings",
    "timed_measures",
    "usable",
    "value",
]

#: the norms a report looks for when study.json names none
_DEFAULT_NORMS = ("l2", "h1", "energy")
#: memory a run added below this (MB) is no measurement: the run lived in memory its process already
#: held (0 MB, or a few pages), so what it needs is unknown; such runs are not drawn, interpolated or
#: ranked by memory
MEMORY_FLOOR_MB = 1.0


def as_float(x: Any, default: float) -> float:
    """``x`` as a finite float, else ``default``."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return default
    return v if math.isfinite(v) else default


def num(df: pd.DataFrame, col: str) -> pd.Series:
    """Column ``col`` as floats (NaN where not a number, all NaN when the column is missing)."""
    if col not in df.columns:
        return pd.Series(np.nan, index=df.index, dtype=float)
    return pd.to_numeric(df[col], errors="coerce").astype(float)


def present(v: Any) -> bool:
    """Whether a table cell holds a value (not None, NaN or NA)."""
    if v is None:
        return False
    try:
        return not (isinstance(v, float) and math.isnan(v)) and not pd.isna(v)
    except (TypeError, ValueError):
        return True


def value(v: Any) -> str:
    """A table cell for a raw value: numbers in scientific notation, integers as such, None as "-"."""
    if not present(v):
        return "-"
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        return str(int(v)) if float(v).is_integer() and abs(v) < 1e6 else fmt(v)
    return str(v)


def file_stem(text: str) -> str:
    """``text`` as part of a file name (every run of other characters than [A-Za-z0-9_.-] as "_")."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)


def is_reference(method: Any) -> bool:
    """Whether runs of the method named ``method`` (results.parquet's "method") are a reference
    solution the other methods are read against: the registered method's ``reference`` flag (the
    FEM reference's), False for a name no installed method has (a study folder may hold runs of a
    method that is not installed here)."""
    try:
        return bool(getattr(get_method(str(method)), "reference", False))
    except SceneError:
        return False


def norms(ctx: ReportContext) -> list[str]:
    """The error norms of the study: study.json's "norms", else those of l2, h1, energy with a column."""
    names = ctx.study.get("norms")
    if names is None:  # an explicit empty list means: this study measures no error norm
        names = [n for n in _DEFAULT_NORMS if f"err_{n}" in ctx.df.columns]
    return [str(n) for n in names]


def norms_with_values(ctx: ReportContext) -> list[str]:
    """The study's norms that have a finite error in an ok run."""
    ok = ctx.ok
    return [n for n in norms(ctx) if np.isfinite(num(ok, f"err_{n}")).any()]


def levels(ctx: ReportContext) -> list[float]:
    """The positive error levels of study.json's "error_levels" (what time-to-reach tables aim at)."""
    out = []
    for v in ctx.study.get("error_levels") or []:
        f = as_float(v, float("nan"))
        if f > 0:
            out.append(f)
    return out


def curves(ok: pd.DataFrame, cols: dict[str, str], keys: pd.Series | None = None) -> dict[str, pd.DataFrame]:
    """{curve name: DataFrame with columns renamed by ``cols`` (new name -> source column)}; ``keys``:
    the curve names of ``ok``'s rows when ``ok`` is a subset (names are those of the whole study)."""
    keys = curve_key(ok) if keys is None else keys.loc[ok.index]
    out = {}
    for name in sorted(keys.unique()):
        rows = ok[keys == name]
        out[name] = pd.DataFrame({new: num(rows, src).to_numpy() for new, src in cols.items()})
        if "loaded" in rows.columns:
            out[name]["loaded"] = rows["loaded"].fillna(False).astype(bool).to_numpy()
    return out


def settings(ok: pd.DataFrame) -> list[tuple[str, pd.DataFrame, str]]:
    """[(setting, its rows, figure-name suffix)]: one entry per ``setting_key`` value (one with
    setting "" and suffix "" when nothing but the label tells curves apart)."""
    keys = setting_key(ok)
    names = sorted(keys.unique())
    if len(names) <= 1:
        return [("", ok, "")]
    return [(name, ok[keys == name], "_" + re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_")) for name in names]


def usable(ctx: ReportContext, norm: str, what: str) -> bool:
    """Whether err_<norm> has a finite value in an ok run; otherwise a note says why not."""
    col = f"err_{norm}"
    if col not in ctx.df.columns:
        ctx.note(f"{what}: column {col} is missing from results.parquet (norm {norm} not computed)")
        return False
    if not np.isfinite(num(ctx.ok, col)).any():
        ctx.note(f"{what}: {col} has no finite value in any ok run (norm {norm} not computed)")
        return False
    return True


def measured_memory(values: pd.Series) -> pd.Series:
    """The memory a run added (MB) where it is a measurement: NaN where not finite or below
    ``MEMORY_FLOOR_MB``."""
    v = pd.to_numeric(values, errors="coerce").astype(float)
    return v.where(np.isfinite(v) & (v >= MEMORY_FLOOR_MB))


def level_count(ok: pd.DataFrame) -> tuple[int, int]:
    """(fewest, most) refinement levels of a curve: distinct finite positive h per curve of ``ok``
    ((0, 0) without an h column or rows)."""
    if ok.empty or "h" not in ok.columns:
        return 0, 0
    keys, h = curve_key(ok), num(ok, "h")
    counts = [int(np.unique(h[(keys == k) & np.isfinite(h) & (h > 0)]).size) for k in keys.unique()]
    counts = [c for c in counts if c > 0]
    return (min(counts), max(counts)) if counts else (0, 0)


def max_levels(ok: pd.DataFrame, col: str) -> int:
    """The most refinement levels (distinct h with a finite positive ``col``) that one curve has."""
    if ok.empty or col not in ok.columns:
        return 0
    keys, h, e = curve_key(ok), num(ok, "h"), num(ok, col)
    return max((n_levels(h[keys == k], e[keys == k]) for k in keys.unique()), default=0)


@dataclass(frozen=True)
class QuantityInfo:
    """How a quantity of interest is shown: with a relative error (``relative``) or by its value."""

    relative: bool
    reference: str  # the recorded reference(s) as text; "" when the runs' records are not there
    why: str = ""  # why no relative error is shown


def _problem_sweep(rows: pd.DataFrame) -> tuple[str, str] | None:
    """The first swept problem parameter (a ``problem.*`` column) taking more than one value in ``rows``."""
    for col in rows.columns:
        if str(col).startswith("problem.") and rows[col].astype(str).nunique() > 1:
            return str(col), ", ".join(value(v) for v in dict.fromkeys(rows[col].tolist()))
    return None


def quantity_info(ctx: ReportContext) -> dict[str, QuantityInfo]:
    """{quantity: how to show it} for every quantity with a finite value in an ok run.

    A relative error is shown only against a meaningful reference, read from the run records: not
    None (a quantity reported by its value), not 0 (the relative error would be |value|), and not one
    value shared by runs of different problems (a swept ``problem.*`` parameter with more than one
    value: then the reference is a nominal value, such as the growth factor 1 of a stable run, and
    not each run's answer). Without run records the table decides: a relative error that is finite
    and not |value| (reference 0)."""
    ok = ctx.ok
    names = sorted({c[2:-6] for c in ctx.df.columns if c.startswith("q_") and c.endswith("_value")})
    names = [q for q in names if np.isfinite(num(ok, f"q_{q}_value")).any()]
    records = ctx.records
    ids = ok["run_id"].astype(str) if "run_id" in ok.columns else pd.Series("", index=ok.index)
    out: dict[str, QuantityInfo] = {}
    for q in names:
        values, rel = num(ok, f"q_{q}_value"), num(ok, f"q_{q}_rel_error")
        refs: dict[Any, Any] = {}
        for i, rid in ids.items():
            entry = ((records.get(rid) or {}).get("quantities") or {}).get(q)
            if isinstance(entry, dict) and np.isfinite(values.loc[i]):
                refs[i] = entry.get("reference")
        has_rel = bool(np.isfinite(rel).any())
        if not refs:  # no run records: judge on the table
            relative = has_rel and not np.allclose(rel, np.abs(values), equal_nan=True)
            out[q] = QuantityInfo(relative, "", "" if relative else "its reference is 0 or not recorded")
            continue
        finite = sorted({f for f in (as_float(r, float("nan")) for r in refs.values() if r is not None)
                         if np.isfinite(f)})
        text = ", ".join(f"{v:g}" for v in finite)
        if not finite:
            out[q] = QuantityInfo(False, "none", "no reference (reported by its value)")
        elif all(v == 0 for v in finite):
            out[q] = QuantityInfo(False, text, "reference 0 (a relative error would repeat |value|)")
        elif len(finite) == 1 and (sweep := _problem_sweep(ok.loc[list(refs)])) is not None:
            out[q] = QuantityInfo(False, text, f"reference {text} for every {sweep[0]} ({sweep[1]}): a nominal "
                                               "value, not each run's answer")
        else:
            out[q] = QuantityInfo(has_rel, text, "" if has_rel else "no relative error recorded")
    return out


def measures(ctx: ReportContext) -> list[tuple[str, str]]:
    """(name, column) of every error with a finite value in an ok run: the study's norms (err_<norm>),
    then the quantities with a meaningful reference (q_<name>_rel_error)."""
    out = [(n, f"err_{n}") for n in norms_with_values(ctx)]
    return out + [(q, f"q_{q}_rel_error") for q, info in quantity_info(ctx).items() if info.relative]


def has_times(ok: pd.DataFrame) -> bool:
    """Whether some run of ``ok`` recorded a positive t_total (what the cost sections need)."""
    return bool((num(ok, "t_total") > 0).any())


def timed_measures(ctx: ReportContext) -> list[tuple[str, str]]:
    """The errors a time-to-reach table can interpolate: error levels given, runs timed, >= 2 levels."""
    if not levels(ctx) or not has_times(ctx.ok):
        return []
    return [(n, c) for n, c in measures(ctx) if max_levels(ctx.ok, c) >= 2]
