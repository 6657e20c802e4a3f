"""What every report section receives: the study, its table, the folder and the document being written."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from . import figures as figs
from .analysis import curve_key, ok_rows
from .document import Document

__all__ = ["ReportContext"]


@dataclass
class ReportContext:
    """One study folder being rendered; a section reads from it and writes into ``doc``.

    ``out``: the study folder (``study.json``, ``results.parquet``, ``runs/<run_id>/``), where the
    report is written; ``study``: study.json as a dict ({} when missing or unreadable); ``df``: the
    results table, one row per run, every status (``ok`` its ok rows); ``kind``: the study kind
    ("run", "patch", "modes", ...: which sections are shown); ``tolerance``: |fitted - expected|
    allowed for a convergence rate to PASS; ``doc``: the report being written (headings, paragraphs,
    tables, figures, in the order sections add them); ``figures``: the pictures the report drew (in
    ``figdir``; pictures a run drew are linked with ``doc.figure`` and not listed); ``notes``: the
    remarks about missing or unusable data, each also shown in the document where it was made.
    """

    out: Path
    study: dict[str, Any]
    df: pd.DataFrame
    kind: str
    tolerance: float
    doc: Document
    figures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    _records: dict[str, dict[str, Any]] | None = field(default=None, repr=False)

    @property
    def figdir(self) -> Path:
        """``out/figures``: where the report's own pictures go."""
        return self.out / "figures"

    def note(self, text: str) -> None:
        """Say in the report, at this point, what is missing or unusable (and list it in ``notes``)."""
        self.notes.append(text)
        self.doc.note(text)

    def figure(self, path: Path, caption: str) -> None:
        """Show a picture the report drew (listed in ``figures``)."""
        self.figures.append(path)
        self.doc.figure(path, caption)

    @property
    def ok(self) -> pd.DataFrame:
        """The rows of the runs that finished ok."""
        return ok_rows(self.df)

    def colour(self) -> dict[str, Any]:
        """{curve name: colour}, the same curve in the same colour in every figure of the report."""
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
