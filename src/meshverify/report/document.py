"""A tiny document model written twice: Markdown (pipe tables, relative figure links) and one
self-contained HTML file (inline CSS, every picture embedded as a base64 PNG data URI)."""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["Document", "fmt", "fmt_rate", "fmt_int"]


def fmt(x: Any) -> str:
    """Scientific notation with 3 significant digits (``1.23e-04``); "-" for None/NaN; text as is."""
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, str):
        return x
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(v):
        return "-"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.2e}"


def fmt_rate(x: Any) -> str:
    """A convergence rate (order ~1) with two decimals, ``2.00``; "-" for None/NaN."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return "-" if x is None else str(x)
    if math.isnan(v):
        return "-"
    return f"{v:.2f}" if abs(v) >= 0.005 else "0.00"  # never "-0.00"


def fmt_int(x: Any) -> str:
    """A count (n_dof, n_zero, ...) as an integer; "-" for None/NaN."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return "-" if x is None else str(x)
    return "-" if math.isnan(v) else str(int(round(v)))


_CSS = """
body{font-family:-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
h1{border-bottom:2px solid #444;padding-bottom:.2em}h2{border-bottom:1px solid #bbb;margin-top:2em}
table{border-collapse:collapse;margin:.8em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:left;vertical-align:top}
th{background:#f0f0f0}tr:nth-child(even) td{background:#fafafa}
td.pass{color:#16702c;font-weight:600}td.fail{color:#b00020;font-weight:600}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.85em;color:#555}.note{background:#fff6d6;border-left:4px solid #e0b000;padding:.4em .8em}
code,pre{background:#f4f4f4;padding:.1em .3em;white-space:pre-wrap;word-break:break-all}
"""


@dataclass
class Document:
    """Ordered blocks: ("h", level, text), ("p", text), ("note", text), ("code", text),
    ("table", headers, rows), ("fig", path, caption)."""

    root: Path
    title: str
    blocks: list[tuple] = field(default_factory=list)

    def heading(self, text: str, level: int = 2) -> None:
        self.blocks.append(("h", level, text))

    def para(self, text: str) -> None:
        self.blocks.append(("p", text))

    def note(self, text: str) -> None:
        """A visible remark about something missing or odd in the data."""
        self.blocks.append(("note", text))

    def code(self, text: str) -> None:
        self.blocks.append(("code", text))

    def table(self, headers: list[str], rows: list[list[Any]]) -> None:
        self.blocks.append(("table", [str(h) for h in headers], [[_cell(c) for c in r] for r in rows]))

    def figure(self, path: Path, caption: str) -> None:
        self.blocks.append(("fig", Path(path), caption))

    # ---- writers --------------------------------------------------------------------------------

    def markdown(self) -> str:
        out = [f"# {self.title}", ""]
        for b in self.blocks:
            kind = b[0]
            if kind == "h":
                out += [f"{'#' * b[1]} {b[2]}", ""]
            elif kind == "p":
                out += [b[1], ""]
            elif kind == "note":
                out += [f"> **Note:** {b[1]}", ""]
            elif kind == "code":
                out += ["```", b[1], "```", ""]
            elif kind == "table":
                headers, rows = b[1], b[2]
                out.append("| " + " | ".join(_md_cell(h) for h in headers) + " |")
                out.append("|" + "|".join("---" for _ in headers) + "|")
                out += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in rows]
                out.append("")
            elif kind == "fig":
                out += [f"![{b[2]}]({self._rel(b[1])})", "", f"*{b[2]}*", ""]
        return "\n".join(out).rstrip() + "\n"

    def html(self) -> str:
        esc = html.escape
        out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
               f"<title>{esc(self.title)}</title><style>{_CSS}</style></head><body>", f"<h1>{esc(self.title)}</h1>"]
        for b in self.blocks:
            kind = b[0]
            if kind == "h":
                out.append(f"<h{b[1]}>{esc(b[2])}</h{b[1]}>")
            elif kind == "p":
                out.append(f"<p>{esc(b[1])}</p>")
            elif kind == "note":
                out.append(f'<p class="note"><b>Note:</b> {esc(b[1])}</p>')
            elif kind == "code":
                out.append(f"<pre>{esc(b[1])}</pre>")
            elif kind == "table":
                out.append("<table><thead><tr>" + "".join(f"<th>{esc(h)}</th>" for h in b[1]) + "</tr></thead><tbody>")
                for r in b[2]:
                    out.append("<tr>" + "".join(_html_td(c) for c in r) + "</tr>")
                out.append("</tbody></table>")
            elif kind == "fig":
                out.append(f"<figure>{self._img(b[1], b[2])}<figcaption>{esc(b[2])}</figcaption></figure>")
        out.append("</body></html>")
        return "\n".join(out) + "\n"

    def _rel(self, path: Path) -> str:
        try:
            return Path(path).resolve().relative_to(self.root.resolve()).as_posix()
        except ValueError:
            return Path(path).as_posix()

    def _img(self, path: Path, caption: str) -> str:
        try:
            data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
        except OSError as exc:
            where = html.escape(self._rel(path))
            return f'<p class="note">picture {where} could not be read: {html.escape(str(exc))}</p>'
        return f'<img alt="{html.escape(caption, quote=True)}" src="data:image/png;base64,{data}">'


def _cell(c: Any) -> str:
    return c if isinstance(c, str) else fmt(c)


def _md_cell(c: str) -> str:
    return " ".join(str(c).split()).replace("|", "\\|") or " "


def _html_td(c: str) -> str:
    cls = ' class="pass"' if c == "PASS" else ' class="fail"' if c == "FAIL" else ""
    return f"<td{cls}>{html.escape(c)}</td>"
