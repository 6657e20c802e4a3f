"""The report of a stability folder: ``report.md``, ``index.html`` and ``figures/*.png``.

Reads ``DIR/results.parquet`` and ``DIR/stability.json`` (written by ``suite.run_suite``), never
solves. Sections: the counts; every FAIL first, with its message; the matrix (method labels x
cases), each cell the worst verdict over the knob's levels with its number and how many levels
reached it; per case what makes it hard, the criterion, a figure of the number against the knob,
the table of verdicts per level (linked to the run's result.json), the messages of the runs that
did not pass and the case's own summary; the environment.
"""

from __future__ import annotations

import html as _html
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..report.document import Document
from .verdict import VERDICTS

__all__ = ["render_stability", "matrix_cells", "cell_text", "label_legend", "describe_method"]

_COLOURS = {"PASS": "#2e7d32", "DIAGNOSED": "#1565c0", "NOT MEASURED": "#616161", "DEGRADED": "#ef6c00",
            "FAIL": "#c62828"}
_BACK = {"PASS": "#e3f4e4", "DIAGNOSED": "#e3ecfa", "NOT MEASURED": "#eeeeee", "DEGRADED": "#fff0dc",
         "FAIL": "#fde0e0"}
_CSS = "".join(f"td.v-{v.lower().replace(' ', '-')}{{background:{_BACK[v]};color:{_COLOURS[v]};font-weight:600}}"
               for v in VERDICTS)
_RANK = {v: i for i, v in enumerate(VERDICTS)}
_ABBR = {"FAIL": "FAIL", "DEGRADED": "DEGR", "NOT MEASURED": "N/M", "DIAGNOSED": "DIAG", "PASS": "PASS"}


def _num(v: Any) -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return ""
    if not math.isfinite(x):
        return "" if math.isnan(x) else "inf"
    if x == 0:
        return "0"
    if 1e-2 <= abs(x) < 1e4:
        return f"{x:.3g}"
    return f"{x:.2g}"


def cell_text(rows: pd.DataFrame) -> dict[str, Any]:
    """The worst verdict of these rows, the number behind it and how many rows reached it."""
    worst = min(rows["verdict"], key=lambda v: _RANK.get(v, -1))
    w = rows[rows["verdict"] == worst]
    vals = pd.to_numeric(w["value"], errors="coerce")
    number = ""
    if vals.notna().any():
        number = _num(vals.max() if worst in ("DEGRADED", "PASS", "FAIL") else vals.dropna().iloc[-1])
    mix = rows["verdict"].value_counts()
    text = worst + (f" {number}" if number else "")
    if len(mix) > 1:
        text += " (" + ", ".join(f"{mix[v]} {_ABBR[v]}" for v in VERDICTS if v in mix) + ")"
    short = _ABBR[worst] + (f" {number}" if number else "") + (f" {len(w)}/{len(rows)}" if len(mix) > 1 else "")
    return {"verdict": worst, "text": text, "short": short, "n": len(rows), "n_worst": len(w)}


def matrix_cells(table: pd.DataFrame) -> tuple[list[str], list[str], dict[tuple[str, str], dict[str, Any]]]:
    """cases, labels (in order of appearance) and {(case, label): cell_text(...)}."""
    cases = list(dict.fromkeys(table["case"]))
    labels = list(dict.fromkeys(table["label"]))
    cells = {(c, lab): cell_text(g) for (c, lab), g in table.groupby(["case", "label"], sort=False)}
    return cases, labels, cells


_BASIS = {1: "linear", 2: "quadratic", 3: "cubic"}
_ELEMENTS = {"P1": "linear (P1 triangles)", "P2": "quadratic (P2 triangles)", "Q1": "bilinear (Q1 quadrilaterals)",
             "Q2": "biquadratic (Q2 quadrilaterals)"}


def _g(v: Any) -> str:
    return f"{v:g}" if isinstance(v, int | float) and not isinstance(v, bool) else str(v)


def _with_defaults(m: dict[str, Any]) -> dict[str, Any]:
    """A [method] table with the method's defaults for the keys it leaves out (a scene refused at
    load carries only what was written)."""
    from ..errors import MeshverifyError
    from ..methods import get_method

    try:
        schema = get_method(str(m.get("name"))).schema()
    except (MeshverifyError, KeyError, TypeError):
        return dict(m)
    from ..schema import REQUIRED

    defaults = {k: opt.default for k, opt in schema.items() if getattr(opt, "default", None) not in (None, REQUIRED)}
    return {**defaults, **m}


def describe_method(m: dict[str, Any]) -> dict[str, str]:
    """{method, scheme, basis, support} of a [method] table, in words (what a label stands for);
    the method's defaults fill the keys the table leaves out."""
    m = _with_defaults(m)
    name = str(m.get("name", "?"))
    if name == "fem":
        element = str(m.get("element", "?"))
        order = m.get("intorder")
        return {"method": "FEM (scikit-fem reference)",
                "scheme": f"Galerkin, element {element}" + (f", quadrature order {_g(order)}" if order else ""),
                "basis": _ELEMENTS.get(element, element), "support": "one element"}
    if name == "rkpm":
        integration = str(m.get("integration", "?"))
        scheme = integration + (f" order {_g(m['order'])}" if integration == "gauss" and "order" in m else "")
        if m.get("cells"):
            scheme += f" on {_g(m['cells'])} cells"
        support = f"{_g(m['support'])} x spacing" if "support" in m else "default"
        if m.get("support_kind") not in (None, "uniform"):
            support += f" ({m['support_kind']})"
        basis = m.get("basis")
        basis_text = _BASIS.get(basis, f"order {_g(basis)}") if basis is not None else "default"
        if m.get("window"):
            basis_text += f", {m['window']} window"
        return {"method": "RKPM", "scheme": scheme + " integration", "basis": basis_text, "support": support}
    if name == "sph":
        scheme = str(m.get("formulation", "?")).replace("_", " ")
        if m.get("gradient"):
            scheme += f", {m['gradient']} gradient"
        return {"method": "SPH", "scheme": scheme, "basis": f"{m.get('kernel', '?')} kernel",
                "support": f"h = {_g(m['h_ratio'])} x spacing" if "h_ratio" in m else "default"}
    if name == "pd":
        return {"method": "peridynamics", "scheme": f"{m.get('model', '?')} model" +
                (f", {m['solver']} solver" if m.get("solver") else ""), "basis": "-",
                "support": f"horizon {_g(m['horizon_ratio'])} x spacing" if "horizon_ratio" in m else "default"}
    rest = ", ".join(f"{k}={_g(v)}" for k, v in m.items() if k not in ("name", "label"))
    return {"method": name, "scheme": rest or "-", "basis": "-", "support": "-"}


def _method_of(row: dict[str, Any], out: Path, cache: dict[str, Any]) -> dict[str, Any] | None:
    """The [method] table a verdict's run had: from its record, or from the refused scene."""
    run_dir = row.get("run_dir")
    if isinstance(run_dir, str) and run_dir:
        if run_dir not in cache:
            try:
                record = json.loads((out / run_dir / "result.json").read_text(encoding="utf-8"))
                cache[run_dir] = (record.get("scene") or {}).get("method")
            except (OSError, ValueError, AttributeError):
                cache[run_dir] = None
        if isinstance(cache[run_dir], dict):
            return cache[run_dir]
    try:
        inputs = json.loads(row.get("inputs") or "[]")
    except (TypeError, ValueError):
        return None
    for inp in inputs if isinstance(inputs, list) else []:
        scene = inp.get("scene") if isinstance(inp, dict) else None
        if isinstance(scene, dict) and isinstance(scene.get("method"), dict):
            return scene["method"]
    return None


def label_legend(table: pd.DataFrame, out: str | Path) -> list[list[str]]:
    """One row per label of ``table`` (in order of appearance): label, method, scheme, basis,
    support, from the [method] tables its runs had (a setting that differs between runs, such as
    a case's knob, lists each value)."""
    out = Path(out)
    cache: dict[str, Any] = {}
    seen: dict[str, dict[str, list[str]]] = {}
    for row in table.to_dict("records"):
        label = str(row.get("label"))
        method = _method_of(row, out, cache)
        entry = seen.setdefault(label, {k: [] for k in ("method", "scheme", "basis", "support")})
        if method is None:
            continue
        for k, v in describe_method(method).items():
            if v not in entry[k]:
                entry[k].append(v)
    return [[label, *(_join(entry[k]) for k in ("method", "scheme", "basis", "support"))]
            for label, entry in seen.items()]


def _join(values: list[str]) -> str:
    """Several settings of one label as one cell: "1.05, 1.5, 2 x spacing" where they differ in the
    leading number only, else joined by "; " ("?" when no run says)."""
    if not values:
        return "?"
    parts = [v.split(" ", 1) for v in values]
    if len(values) > 1 and all(len(p) == 2 and p[1] == parts[0][1] and _as_float(p[0]) is not None for p in parts):
        numbers = sorted((p[0] for p in parts), key=lambda x: float(x))
        return ", ".join(numbers) + " " + parts[0][1]
    return "; ".join(values)


class _Doc(Document):
    """The Document of ``meshverify.report`` with cells coloured by verdict and [text](href) links."""

    def html(self) -> str:
        out = super().html().replace("</style>", _CSS + "</style>", 1)

        def td(m: re.Match) -> str:
            body = m.group(1)
            verdict = next((v for v in VERDICTS if _html.unescape(body).lstrip("[").startswith(v)), None)
            body = re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r'<a href="\2">\1</a>', body)
            cls = f' class="v-{verdict.lower().replace(" ", "-")}"' if verdict else ""
            return f"<td{cls}>{body}</td>"

        return re.sub(r'<td(?: class="[^"]*")?>(.*?)</td>', td, out)


def _link(text: str, run_dir: Any) -> str:
    return f"[{text}]({run_dir}/result.json)" if isinstance(run_dir, str) and run_dir else text


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _as_float(level: str) -> float | None:
    try:
        v = json.loads(level)
    except (TypeError, ValueError):
        return None
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else None


def _ordered_levels(rows: pd.DataFrame) -> list[str]:
    """The levels in the order of the knob (numeric levels sorted; others as they came)."""
    levels = list(dict.fromkeys(rows["level"]))
    if all(_as_float(v) is not None for v in levels):
        return sorted(levels, key=_as_float)
    return levels


def _figure(case: dict[str, Any], rows: pd.DataFrame, path: Path) -> Path | None:
    plt = _plt()
    levels = _ordered_levels(rows)
    labels = list(dict.fromkeys(rows["label"]))
    numeric = all(_as_float(v) is not None for v in levels)
    if case["knob"] == "problem" or len(levels) > 8:  # many or unordered levels: a verdict map
        fig, ax = plt.subplots(figsize=(1.0 + 0.55 * len(levels), 0.8 + 0.32 * len(labels)))
        from matplotlib.colors import ListedColormap

        grid = np.full((len(labels), len(levels)), np.nan)
        for _, r in rows.iterrows():
            grid[labels.index(r["label"]), levels.index(r["level"])] = _RANK[r["verdict"]]
        ax.imshow(grid, cmap=ListedColormap([_BACK[v] for v in VERDICTS]), vmin=-0.5, vmax=len(VERDICTS) - 0.5,
                  aspect="auto")
        for _, r in rows.iterrows():
            i, j = labels.index(r["label"]), levels.index(r["level"])
            ax.text(j, i, _ABBR[r["verdict"]], ha="center", va="center",
                    fontsize=6, color=_COLOURS[r["verdict"]])
        ax.set_xticks(range(len(levels)), levels, rotation=60, ha="right", fontsize=7)
        ax.set_yticks(range(len(labels)), labels, fontsize=7)
        ax.set_xlabel(case["knob"])
    else:
        import matplotlib

        cmap = matplotlib.colormaps["tab10" if len(labels) <= 10 else "tab20"]
        fig, ax = plt.subplots(figsize=(7.5, 4.5))
        markers = {"PASS": "o", "DEGRADED": "s", "DIAGNOSED": "x", "NOT MEASURED": "+", "FAIL": "X"}
        pos = {lv: (_as_float(lv) if numeric else float(i)) for i, lv in enumerate(levels)}
        xs_all = [pos[v] for v in levels]
        vals = pd.to_numeric(rows["value"], errors="coerce")
        finite = vals[np.isfinite(vals) & (vals > 0 if case.get("log_value", True) else True)]
        floor = float(finite.min()) / 3 if len(finite) else 1.0
        for k, lab in enumerate(labels):
            g = rows[rows["label"] == lab]
            x = np.array([pos[v] for v in g["level"]])
            y = pd.to_numeric(g["value"], errors="coerce").to_numpy()
            c = cmap(k % cmap.N)
            ok = np.isfinite(y)
            ax.plot(x[ok], y[ok], "-", color=c, lw=1, label=lab)
            for xi, yi, v in zip(x, y, g["verdict"], strict=True):
                ax.plot(xi, yi if np.isfinite(yi) else floor, markers[v], color=c, ms=6 if v != "FAIL" else 9,
                        mec=_COLOURS[v] if v in ("FAIL", "DEGRADED") else c, mew=1.5)
        if case.get("log_value", True) and len(finite):
            ax.set_yscale("log")
        if not numeric:
            ax.set_xticks(xs_all, levels)
        elif min(xs_all) > 0 and max(xs_all) / min(xs_all) > 20:
            ax.set_xscale("log")
        if case["knob"] == "nu":  # 1 - 2 nu is the natural axis of locking
            ax.set_xscale("function", functions=(lambda v: -np.log10(np.clip(1 - 2 * v, 1e-12, None)),
                                                 lambda t: (1 - 10 ** (-t)) / 2))
            ax.set_xticks(xs_all, [str(v) for v in levels])
        ax.set_xlabel(case["knob"])
        ax.set_ylabel(rows["measure"].mode().iloc[0] if len(rows) else case["measure"])
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6, ncol=2 if len(labels) > 8 else 1, loc="best")
        ax.set_title("o PASS   s DEGRADED   x DIAGNOSED, + NOT MEASURED (drawn at the bottom)   X FAIL", fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def render_stability(out: str | Path) -> dict[str, Any]:
    """Write report.md, index.html and figures/<case>.png of a stability folder."""
    from ..errors import MeshverifyError

    out = Path(out)
    try:
        table = pd.read_parquet(out / "results.parquet")
        meta = json.loads((out / "stability.json").read_text())
    except (OSError, ValueError) as exc:
        raise MeshverifyError(f"{str(out)!r} holds no stability results (results.parquet and stability.json): "
                              f"{exc}; run `meshverify stability --out DIR` first") from None
    doc = _Doc(out, "Hard cases: " + meta.get("name", "stability"))
    figures: list[Path] = []
    counts = {v: int((table["verdict"] == v).sum()) for v in VERDICTS}
    doc.para(f"{len(table)} verdicts over {table['case'].nunique()} cases and {table['label'].nunique()} method "
             f"labels: " + ", ".join(f"{v} {counts[v]}" for v in ("PASS", "DIAGNOSED", "DEGRADED", "NOT MEASURED",
                                                                  "FAIL")) +
             f". Ran in {meta.get('seconds', float('nan')):.0f} s (runs found in the cache take no time) with "
             f"`{meta.get('command', '')}`, meshverify {meta.get('version', '?')}, {meta.get('created', '')}.")
    doc.para("PASS: finite, ok and within the case's accuracy bound. DIAGNOSED: refused at load or stopped with a "
             "message naming the cause and a fix. DEGRADED: finite and ok but outside the bound (the number is the "
             "factor). NOT MEASURED: finite and ok, but the run has nothing the case's criterion can compare (no error "
             "norm, reference quantity or conserved energy): counted apart, never a PASS. FAIL: silent (NaN/inf in the "
             "record, ok with a missing quantity, an energy blow-up not "
             "stopped, an unexpected exception, past the time budget).")
    doc.heading("FAIL first")
    fails = table[table["verdict"] == "FAIL"]
    if len(fails):
        doc.table(["case", "label", "level", "why", "run"],
                  [[r["case"], r["label"], r["level"], r["message"], _link("result.json", r["run_dir"])]
                   for _, r in fails.iterrows()])
    else:
        doc.para("No run failed silently.")
    cases, labels, cells = matrix_cells(table)
    doc.heading("Matrix")
    doc.para("Each cell: the worst verdict of the method on the case over the knob's levels, the number behind it "
             "(the largest factor, error, step ratio or slope among the runs with that verdict) and, when the levels "
             "differ, how many reached each verdict.")
    doc.table(["label", *cases], [[lab, *(cells[(c, lab)]["text"] if (c, lab) in cells else "." for c in cases)]
                                  for lab in labels])
    doc.heading("Verdicts only", 3)
    doc.para("The matrix without its numbers: which methods stay stable where.")
    doc.table(["label", *cases], [[lab, *(cells[(c, lab)]["verdict"] if (c, lab) in cells else "." for c in cases)]
                                  for lab in labels])
    legend = label_legend(table, out)
    if legend:
        doc.heading("What the labels mean", 3)
        doc.para("Each label names a method and its settings (read from the runs' records): RKPM labels are "
                 "rkpm-INTEGRATION, \"-q\" for the quadratic basis and \"-aN\" for a support of N times the nodal "
                 "spacing; a setting that a case varies (its knob) lists every value it took.")
        doc.table(["label", "method", "scheme", "basis", "support"], legend)
    from .registry import available_cases

    registered = available_cases()
    for case in meta["cases"]:
        rows = table[table["case"] == case["name"]]
        if not len(rows):
            continue
        doc.heading(f"{case['title']} (`{case['name']}`)")
        doc.para(f"Hard: {case['hard']}. Knob: {case['knob']} = {', '.join(case['levels'])}. "
                 f"Criterion: {case['criterion']}. {case['n_runs']} runs, {case['seconds']:.0f} s.")
        try:
            fig = _figure(case, rows, out / "figures" / f"{case['name']}.png")
        except Exception as exc:  # noqa: BLE001 - a figure that cannot be drawn is named, not hidden
            doc.note(f"figure not drawn: {type(exc).__name__}: {exc}")
            fig = None
        if fig is not None:
            figures.append(fig)
            doc.figure(fig, f"{case['name']}: {rows['measure'].mode().iloc[0]} against {case['knob']}")
        levels = _ordered_levels(rows)
        per: dict[tuple[str, str], str] = {}
        for _, r in rows.iterrows():
            per[(r["label"], r["level"])] = _link(r["verdict"] + (f" {_num(r['value'])}" if _num(r["value"]) else ""),
                                                  r["run_dir"])
        if len(levels) <= 12:
            doc.table(["label", *levels], [[lab, *(per.get((lab, lv), ".") for lv in levels)]
                                           for lab in dict.fromkeys(rows["label"])])
        reg = registered.get(case["name"])
        if reg is not None and reg.summary is not None:
            try:
                title, headers, srows = reg.summary(rows)
                doc.heading(title, 3)
                doc.table(headers, srows)
            except Exception as exc:  # noqa: BLE001
                doc.note(f"summary not computed: {type(exc).__name__}: {exc}")
        doc.heading("Messages", 3)
        msgs = rows.sort_values("verdict", key=lambda s: s.map(_RANK))
        doc.table(["verdict", "label", "level", "message"],
                  [[r["verdict"], r["label"], r["level"], r["message"] or "-"] for _, r in msgs.iterrows()])
    env = meta.get("environment") or {}
    doc.heading("Environment")
    doc.para(f"Python {env.get('python', '?')} on {env.get('machine', '?')}, {env.get('cpus', '?')} CPUs; " +
             ", ".join(f"{k} {v}" for k, v in (env.get("packages") or {}).items()))
    md, ht = out / "report.md", out / "index.html"
    md.write_text(doc.markdown())
    ht.write_text(doc.html())
    return {"markdown": md, "html": ht, "figures": figures}
