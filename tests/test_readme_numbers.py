"""Every figure README.md quotes comes from a generated file in reports/ (issue 11, item 7).

A figure is a number with a decimal point (two or more digits after it, or in scientific notation)
or a percentage, outside code spans and code blocks (those are commands and file contents). A
README comment ``<!-- source: reports/A/report.md reports/A/results.parquet -->`` names the files
that the figures after it (up to the next such comment or heading) come from; a figure is found
when some number of those files (a report's markdown or JSON, any numeric cell of a
results.parquet) equals it at the precision the README prints, in the same unit or scaled by 1e2
(percent), 1e3 (mm, ms) or 1e6 (us). Figures without a source comment are looked up in every
generated file, which proves much less (a file of 1e4 numbers holds most 3-digit figures by
chance), so the quoted tables carry their sources. Figures that are not ours (the independent
implementations an issue quotes) are listed in ``QUOTED`` with where they come from."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).parent.parent

#: figures the README quotes from elsewhere, with where they come from
QUOTED = {
    "21.462": "independent axisymmetric FEM of issue 14 (L_f)",
    "7.353": "independent axisymmetric FEM of issue 14 (R_f)",
    "21.46": "independent axisymmetric FEM of issue 14 (L_f, Richardson)",
    "7.37": "independent axisymmetric FEM of issue 14 (R_f, Richardson)",
    "1.22": "independent PD implementation of issue 11 (plate error at dx 1/200, percent)",
}

NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d+(?:e[-+]?\d+)?|\d+e[-+]?\d+)(?:\s?%)?(?![\w.])", re.IGNORECASE)


SOURCE = re.compile(r"<!--\s*source:(.*?)-->", re.S)


def readme_figures() -> list[tuple[str, tuple[str, ...]]]:
    """[(figure, its source files)] in README order; sources () where none is named."""
    text = (ROOT / "README.md").read_text()
    text = re.sub(r"```.*?```", " ", text, flags=re.S)  # code blocks
    out: list[tuple[str, tuple[str, ...]]] = []
    sources: tuple[str, ...] = ()
    for line in text.splitlines():
        if line.startswith("#"):
            sources = ()
        m = SOURCE.search(line)
        if m:
            sources = tuple(m.group(1).split())
            continue
        for n in NUMBER.finditer(re.sub(r"`[^`]*`", " ", line)):  # code spans are commands
            tok = n.group(0).replace(" ", "")
            mant = tok.rstrip("%").lstrip("+-").lower().split("e")[0]
            digits = len(mant.split(".")[1]) if "." in mant else 0
            if tok.endswith("%") or "e" in tok.lower() or digits >= 2:
                out.append((tok, sources))
    return out


def generated_numbers(files: tuple[str, ...] = ()) -> list[float]:
    """Every number of the named files (paths under the repository), or of every generated file
    under reports/ (run records excluded) when none are named."""
    paths = [ROOT / f for f in files] if files else [
        p for p in (ROOT / "reports").rglob("*") if "runs" not in p.relative_to(ROOT / "reports").parts]
    values: list[float] = []
    for path in paths:
        assert path.is_file() or not files, f"README names a source that does not exist: {path}"
        if not path.is_file():
            continue
        if path.suffix in (".md", ".json"):
            values += [float(t.rstrip("%").replace(" ", "")) for t in NUMBER.findall(path.read_text(errors="ignore"))]
        elif path.suffix == ".parquet":
            df = pd.read_parquet(path)
            for col in df.columns:
                v = pd.to_numeric(df[col], errors="coerce").to_numpy(float)
                values += [float(x) for x in v if math.isfinite(x)]
    return values


def _matches(token: str, pool: list[float]) -> bool:
    text = token.rstrip("%").strip()
    v = abs(float(text))
    mant = text.lstrip("+-").lower().split("e")
    decimals = len(mant[0].split(".")[1]) if "." in mant[0] else 0
    exponent = int(mant[1]) if len(mant) > 1 else 0
    half = 0.5 * 10.0 ** (exponent - decimals)
    return any(abs(abs(g) * s - v) <= half * (1 + 1e-9) for g in pool for s in (1.0, 1e2, 1e3, 1e6))


def test_every_readme_figure_is_generated():
    pools: dict[tuple[str, ...], list[float]] = {}
    missing = []
    for token, sources in readme_figures():
        if token.rstrip("%").lstrip("+-") in QUOTED:
            continue
        if sources not in pools:
            pools[sources] = sorted(set(generated_numbers(sources)))
        if not _matches(token, pools[sources]):
            missing.append(f"{token} (source: {' '.join(sources) or 'any generated file'})")
    assert not missing, f"README figures found in no generated file: {missing}"


def test_the_figure_scanner_finds_and_rejects():
    """The scanner itself: it reads figures outside code, and a figure no file holds is missing."""
    assert _matches("21.463", [0.0214631]) and _matches("+0.51 %", [0.00512]) and not _matches("21.463", [0.021465])
    assert _matches("1.5e-7", [1.52e-7]) and not _matches("1.5e-7", [1.6e-7])
    json.dumps(readme_figures())  # plain strings
