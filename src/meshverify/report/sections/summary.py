"""Summary: what the study is, how many runs finished, its curves, norms, error levels and sweeps."""

from __future__ import annotations

import re

from ..analysis import curve_key
from ..context import ReportContext
from ..document import fmt, fmt_int
from ..tables import level_count, levels, norms_with_values, num, timed_measures, value
from . import register_section, study_kinds

_WORDS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven", "twelve")
#: "four levels", "3 refinement levels", "five resolutions" in a study's description
_STATED = re.compile(r"\b(" + "|".join(_WORDS) + r"|\d+)(\s+(?:refinement\s+)?(?:levels|resolutions))\b",
                     re.IGNORECASE)


def _count_text(lo: int, hi: int) -> str:
    def word(n: int) -> str:
        return _WORDS[n] if n < len(_WORDS) else str(n)

    return word(hi) if lo == hi else f"{word(lo)} to {word(hi)}"


def _description(text: str, counts: tuple[int, int]) -> str:
    """The study's description with a stated number of levels replaced by the count in the data
    (a quick run of a study written for four levels has three), saying what the file said."""
    lo, hi = counts
    if hi < 1:
        return text

    def swap(m: re.Match) -> str:
        stated = m.group(1).lower()
        n = _WORDS.index(stated) if stated in _WORDS else int(stated)
        if lo == hi == n:
            return m.group(0)
        return f"{_count_text(lo, hi)}{m.group(2)} (in this run; the study file says {m.group(1)})"

    return _STATED.sub(swap, text)


def render(ctx: ReportContext) -> None:
    """The summary table; a note when no run finished ok, or when no section serves the study's kind."""
    doc, df, study, kind = ctx.doc, ctx.df, ctx.study, ctx.kind
    doc.heading("Summary")
    if study.get("description"):
        doc.para(_description(str(study["description"]), level_count(ctx.ok)))
    n_ok = len(ctx.ok)
    n_bad = len(df) - n_ok
    curves = sorted(curve_key(ctx.ok).unique()) if n_ok else []
    rows = [["kind", kind], ["runs", fmt_int(len(df))], ["ok", fmt_int(n_ok)], ["failed / not ok", fmt_int(n_bad)],
            ["curves (labels)", ", ".join(curves) or "-"]]
    lo, hi = level_count(ctx.ok)
    if kind == "run" and hi > 1:
        hs = num(ctx.ok, "h")
        hs = hs[hs > 0]
        rows.append(["refinement levels per label", (f"{lo}" if lo == hi else f"{lo} to {hi}")
                     + f" (h = {fmt(hs.max())} .. {fmt(hs.min())})"])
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
