"""The shipped reports are current for the code (issue 11, item 1; issue 22, item 5): every run under
reports/<study>/ carries the hash of the modules that compute a run of its scene under the source
installed here (``meshverify.fingerprint.code_fingerprint(scene, kind)``), and every verdict of
reports/hard_cases/ the hash of its judge's modules and of its runs' (``meshverify report --check``
shows the same, with the library versions too), so a code change that can change a shipped number
cannot land without regenerating the report that holds it. The library versions are not asserted: a
clean CI install may resolve a newer numpy or scipy than the machine that computed the reports (the
records name theirs)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from meshverify.fingerprint import code_fingerprint
from meshverify.stability.suite import stale_verdicts

ROOT = Path(__file__).parent.parent
HARD_CASES = ROOT / "reports" / "hard_cases"
STUDY_REPORTS = sorted(p.parent for p in (ROOT / "reports").glob("*/study.json")
                       if (ROOT / "studies" / f"{p.parent.name}.toml").is_file())


def test_every_shipped_study_has_its_report():
    assert {p.name for p in STUDY_REPORTS} == {p.stem for p in (ROOT / "studies").glob("*.toml")}


@pytest.mark.parametrize("folder", STUDY_REPORTS, ids=[p.name for p in STUDY_REPORTS])
def test_shipped_report_was_computed_by_this_source(folder):
    kind = json.loads((folder / "study.json").read_text()).get("kind", "run")
    runs = pd.read_parquet(folder / "results.parquet")["run_id"]
    stale = []
    for run_id in runs:
        record = json.loads((folder / "runs" / str(run_id) / "result.json").read_text())
        if (record.get("code") or {}).get("code") != code_fingerprint(record["scene"], kind)["code"]:
            stale.append(str(run_id))
    assert not stale, (f"{folder.name}: {len(stale)} of {len(runs)} runs were computed by other source; regenerate "
                       f"with `meshverify study studies/{folder.name}.toml --out reports/{folder.name}`")


def test_shipped_hard_case_report_was_decided_by_this_source():
    res = stale_verdicts(HARD_CASES, libraries=False)
    assert res["current"] and not res["stale"], (
        f"hard_cases: {len(res['stale'])} of {len(res['stale']) + len(res['current'])} verdicts were decided by "
        f"other source (first: {res['stale'][0] if res['stale'] else None}); regenerate with "
        "`meshverify stability --out reports/hard_cases --jobs 2`")


COST = ROOT / "reports" / "cost_of_accuracy" / "results.parquet"


def test_cost_report_has_both_clocks_memory_and_repeats_for_every_run():
    """Issue 12: results.parquet has t_solution, t_verify, t_compile and the peak memory of every run,
    each solution timed ``repeat`` (3) times."""
    df = pd.read_parquet(COST)
    for col in ("t_solution", "t_verify", "t_compile", "peak_rss_mb", "rss_start_mb"):
        assert df[col].notna().all() and (df[col] >= 0).all(), col
    assert (df["repeat"] == 3).all()


def test_cost_report_time_rises_with_the_unknowns_within_each_curve():
    """Issue 12: warm, repeated timings: within each curve (label, problem, node jitter) a finer run
    is not cheaper than a coarser one. Slack: 5 ms absolute (timer and scheduler noise on runs of
    a few milliseconds), nothing relative."""
    df = pd.read_parquet(COST)
    bad = []
    for key, curve in df[df["status"] == "ok"].groupby(["label", "problem", "nodes.jitter"]):
        curve = curve.sort_values("n_dof")
        t = curve["t_solution"].to_numpy()
        for i in range(len(t) - 1):
            if t[i + 1] < t[i] - 5e-3:
                bad.append(f"{key}: {curve['n_dof'].iloc[i]} dofs {t[i]:.4f} s > {curve['n_dof'].iloc[i + 1]} dofs "
                           f"{t[i + 1]:.4f} s")
    assert not bad, bad
