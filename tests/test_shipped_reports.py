"""The shipped study reports are current for the code (issue 11, item 1): every run under
reports/<study>/ was computed by the source installed here (``meshverify report --check`` shows the
same, with the library versions too), so a code change without regenerating the reports cannot
land unnoticed. The library versions are not asserted: a clean CI install may resolve a newer
numpy or scipy than the machine that computed the reports (the records name theirs)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from meshverify.fingerprint import code_fingerprint

ROOT = Path(__file__).parent.parent
STUDY_REPORTS = sorted(p.parent for p in (ROOT / "reports").glob("*/study.json")
                       if (ROOT / "studies" / f"{p.parent.name}.toml").is_file())


def test_every_shipped_study_has_its_report():
    assert {p.name for p in STUDY_REPORTS} == {p.stem for p in (ROOT / "studies").glob("*.toml")}


@pytest.mark.parametrize("folder", STUDY_REPORTS, ids=[p.name for p in STUDY_REPORTS])
def test_shipped_report_was_computed_by_this_source(folder):
    source = code_fingerprint()["code"]
    runs = pd.read_parquet(folder / "results.parquet")["run_id"]
    stale = []
    for run_id in runs:
        record = json.loads((folder / "runs" / str(run_id) / "result.json").read_text())
        if (record.get("code") or {}).get("code") != source:
            stale.append(str(run_id))
    assert not stale, (f"{folder.name}: {len(stale)} of {len(runs)} runs were computed by other source; regenerate "
                       f"with `meshverify study studies/{folder.name}.toml --out reports/{folder.name}`")
