"""Studies: expansion, validation before running, cache and resume, failures recorded, Dask."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from meshverify.errors import SceneError
from meshverify.studies import run_study, study_from_dict

SMALL = {
    "name": "small",
    "kind": "run",
    "base": {"problem": {"name": "poisson_sine"}, "nodes": {"kind": "grid", "spacing": 0.25},
             "outputs": {"norms": ["l2", "h1"], "vtu": False}},
    "sweep": {
        "methods": [{"name": "fem", "element": "P1"}, {"name": "rkpm", "integration": "scni"},
                    # a quadratic basis with too small a support: this run must fail, alone
                    {"name": "rkpm", "integration": "scni", "basis": 2, "support": 1.2, "label": "broken"}],
        "product": {"nodes.spacing": [0.25, 0.125]},
    },
    "expected_rates": {"fem-P1": {"l2": 2.0, "h1": 1.0}},
}


def test_expansion_labels_and_keys():
    study = study_from_dict(SMALL)
    assert [r.label for r in study.runs] == ["fem-P1", "fem-P1", "rkpm-scni", "rkpm-scni", "broken", "broken"]
    assert [r.swept["nodes.spacing"] for r in study.runs] == [0.25, 0.125] * 3
    assert len({r.key for r in study.runs}) == 6


def test_bad_study_is_rejected_before_anything_runs(tmp_path):
    bad = json.loads(json.dumps(SMALL))
    bad["sweep"]["product"]["nodes.spacing"] = [0.25, -1.0]
    with pytest.raises(SceneError, match=r"^run 1 \(fem-P1, .*\): nodes.spacing = -1.0 .*is out of range"):
        study_from_dict(bad)
    bad = json.loads(json.dumps(SMALL))
    bad["sweeps"] = bad.pop("sweep")
    with pytest.raises(SceneError, match=r"^sweeps = .* is an unknown key \(did you mean 'sweep'\?\)"):
        study_from_dict(bad)
    bad = json.loads(json.dumps(SMALL))
    bad["sweep"]["zip"] = {"nodes.seed": [1, 2], "nodes.jitter": [0.1]}
    with pytest.raises(SceneError, match="^sweep.zip = .* has lists of different lengths"):
        study_from_dict(bad)


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    summary = run_study(study_from_dict(SMALL), out, progress=False)
    return out, summary


def test_results_table_and_failure_recorded(local_run):
    out, summary = local_run
    assert (summary["ran"], summary["cached"], summary["failed"]) == (6, 0, 2)
    table = pd.read_parquet(out / "results.parquet")
    assert len(table) == 6
    ok = table[table.status == "ok"]
    assert set(ok.label) == {"fem-P1", "rkpm-scni"}
    broken = table[table.label == "broken"]
    assert (broken.status == "failed").all() and broken.error.str.contains("RK moment matrix").all()
    p1 = ok[ok.label == "fem-P1"].sort_values("h")
    slope = np.polyfit(np.log(p1.h), np.log(p1.err_l2), 1)[0]
    assert slope == pytest.approx(1.90, abs=0.05)  # P1 from h = 1/4 to 1/8: 1.90, approaching 2
    assert {"t_assemble", "t_solve", "t_total", "n_dof", "nodes.spacing", "version"} <= set(table.columns)
    meta = json.loads((out / "study.json").read_text())
    assert meta["expected_rates"] == {"fem-P1": {"l2": 2.0, "h1": 1.0}} and meta["environment"]["packages"]


#: columns the machine measures besides times and memory: its load, its cores, whether it was loaded
MACHINE_COLUMNS = ("load_start", "load_end", "cpus", "loaded")


def _unmeasured(table: pd.DataFrame) -> pd.DataFrame:
    """The table without what a machine measures (times, memory, load), which differs between runs."""
    return table.drop(columns=[c for c in table if c.startswith("t_") or c.endswith("_mb") or c in MACHINE_COLUMNS])


def test_cache_resume_and_force(local_run):
    out, first = local_run
    study = study_from_dict(SMALL)
    again = run_study(study, out, progress=False, retry_failed=False)
    assert (again["ran"], again["cached"]) == (0, 6)
    retried = run_study(study, out, progress=False)  # the two failed runs are run again, and fail again
    assert (retried["ran"], retried["cached"], retried["failed"]) == (2, 4, 2)
    # an interrupted study: one result missing, one half-written (not valid JSON)
    (out / "runs" / study.runs[0].key / "result.json").unlink()
    (out / "runs" / study.runs[2].key / "result.json").write_text('{"status": "o')
    resumed = run_study(study, out, progress=False, retry_failed=False)
    assert (resumed["ran"], resumed["cached"]) == (2, 4)
    pd.testing.assert_frame_equal(_unmeasured(resumed["table"]), _unmeasured(first["table"]))
    assert run_study(study, out, force=True, progress=False)["ran"] == 6


def test_the_cache_comparison_ignores_the_machine_load(tmp_path, monkeypatch):
    """Issue 28: the same timed study under two different load readings gives the same table once
    what the machine measures is left out (the flaky comparison compared load_start)."""
    import os

    timed = {**SMALL, "repeat": 2}
    tables = []
    for load in (0.5, 37.0):
        monkeypatch.setattr(os, "getloadavg", lambda load=load: (load, load, load))
        tables.append(run_study(study_from_dict(timed), tmp_path / "timed", force=True, progress=False)["table"])
        assert set(pd.to_numeric(tables[-1]["load_start"], errors="coerce").dropna()) == {load}
    assert tables[1]["loaded"].any() and not tables[0]["loaded"].any()  # 37 > the cores: marked
    pd.testing.assert_frame_equal(_unmeasured(tables[1]), _unmeasured(tables[0]))


@pytest.mark.slow
def test_parallel_processes_and_dask_local_cluster_give_the_same_table(local_run, tmp_path):
    _, local = local_run
    cols = ["run_id", "label", "status", "n_dof", "err_l2", "err_h1"]
    procs = run_study(study_from_dict(SMALL), tmp_path / "procs", jobs=2, progress=False)
    dask = run_study(study_from_dict(SMALL), tmp_path / "dask", jobs=2, scheduler="local", progress=False)
    for other in (procs, dask):
        pd.testing.assert_frame_equal(other["table"][cols], local["table"][cols])


def test_a_swept_label_names_each_run():
    from meshverify.studies import expand_runs, load_study

    study = load_study(Path(__file__).parent.parent / "studies" / "sph_tensile_instability.toml")
    runs = expand_runs(study)
    assert [r.label for r in runs] == ["UL tension", "UL compression", "UL + artificial stress",
                                       "UL + artificial viscosity", "TL tension"]
    assert runs[2].scene["effects"]["artificial_stress"] == {"epsilon": 0.3, "n": 4}
    assert "label" not in runs[0].swept and runs[4].scene["method"]["formulation"] == "total_lagrangian"


def test_curves_never_mix_runs_that_differ_in_a_swept_key():
    from meshverify.report.analysis import curve_key

    study = study_from_dict({
        "name": "mixed", "description": "", "duration": "", "norms": ["l2"],
        "base": {"problem": {"name": "poisson_sine"}, "nodes": {"kind": "perturbed", "spacing": 0.25}},
        "sweep": {"methods": [{"name": "rkpm", "integration": "scni"},
                              {"name": "rkpm", "integration": "scni", "support": 3.0}],
                  "product": {"nodes.spacing": [0.25, 0.125], "nodes.jitter": [0.0, 0.2]}}})
    # two methods that differ only in support get their own labels
    assert sorted({r.label for r in study.runs}) == ["rkpm-scni support=3.0", "rkpm-scni support=None"]
    table = pd.DataFrame([{"label": r.label, "h": r.scene["nodes"]["spacing"], **r.swept} for r in study.runs])
    keys = curve_key(table)
    assert keys.nunique() == 4 and (keys.value_counts() == 2).all()  # 2 labels x 2 jitters, 2 levels each
    assert "rkpm-scni support=3.0 nodes.jitter=0.2" in set(keys)


def test_an_expected_rate_for_no_curve_is_refused_at_load():
    data = json.loads(json.dumps(SMALL))
    data["expected_rates"] = {"fem-P3": {"l2": 2.0}}
    with pytest.raises(SceneError) as err:
        study_from_dict(data)
    assert str(err.value).startswith("expected_rates.fem-P3 = {'l2': 2.0} names no curve of this study (a typo?)")


def test_strict_study_and_patch_exit_1_with_one_line_per_failure(tmp_path, cli):
    study = tmp_path / "s.toml"
    study.write_text('''name = "strict"
description = "one rate FAIL and two failed runs"
duration = "seconds"
norms = ["l2"]
[base]
problem = { name = "poisson_sine" }
nodes = { kind = "grid", spacing = 0.25 }
outputs = { norms = ["l2"], vtu = false }
[sweep]
methods = [{ name = "fem", element = "P1" },
           { name = "rkpm", integration = "scni", basis = 2, support = 1.2, label = "broken" }]
product = { "nodes.spacing" = [0.25, 0.125] }
[expected_rates]
"fem-P1" = { l2 = 3.0 }
''')
    code, out, err = cli("study", study, "--out", tmp_path / "out", "--strict", "--no-report", "--no-progress")
    lines = [ln for ln in err.splitlines() if ln.startswith(("rate FAIL", "failed run"))]
    assert code == 1 and len(lines) == 3  # two failed runs of "broken", fem-P1's l2 rate 2 against 3
    assert "rate FAIL    fem-P1 l2: judged on 3 finest, fitted 1.90, expected 3.00" in lines  # measured 1.90
    code, _, _ = cli("study", study, "--out", tmp_path / "out", "--no-report", "--no-progress")
    assert code == 0  # without --strict the same study is a report, not a verdict
    code, _, err = cli("patch", "--nodes", "random", "--spacing", "0.25", "--linear-only", "--strict")
    assert code == 1 and "patch FAIL   patch_linear rkpm dni" in err  # DNI fails the patch test


def test_junit_has_one_case_per_run_rate_and_patch_row_with_the_failures(tmp_path, cli):
    """issue 16, item 3: the JUnit file that CI dashboards read, on a study with one rate FAIL and two
    failed runs, and on a patch suite where DNI fails."""
    import xml.etree.ElementTree as ET

    study = tmp_path / "s.toml"
    study.write_text('''name = "strict"
description = "one rate FAIL and two failed runs"
duration = "seconds"
norms = ["l2"]
[base]
problem = { name = "poisson_sine" }
nodes = { kind = "grid", spacing = 0.25 }
outputs = { norms = ["l2"], vtu = false }
[sweep]
methods = [{ name = "fem", element = "P1" },
           { name = "rkpm", integration = "scni", basis = 2, support = 1.2, label = "broken" }]
product = { "nodes.spacing" = [0.25, 0.125] }
[expected_rates]
"fem-P1" = { l2 = 3.0 }
''')
    code, out, _ = cli("study", study, "--out", tmp_path / "out", "--no-report", "--no-progress",
                       "--junit", tmp_path / "study.xml", "--json")
    assert code == 0
    suite = ET.parse(tmp_path / "study.xml").getroot().find("testsuite")
    cases = suite.findall("testcase")
    failed = {c.get("classname") + " " + c.get("name"): c.find("failure").get("message")
              for c in cases if c.find("failure") is not None}
    assert len(cases) == 5 and suite.get("failures") == "3"  # 4 runs + fem-P1's l2 rate
    assert failed["strict.fem-P1 rate l2"].startswith("rate FAIL: judged on 3 finest, fitted 1.90, expected 3.00")
    assert sum(k.startswith("strict.broken run") for k in failed) == 2
    assert all("RK moment matrix" in v for k, v in failed.items() if k.startswith("strict.broken"))
    rates = json.loads(out[out.index("["):out.rindex("]") + 1])
    assert [(r["curve"], r["norm"], r["result"]) for r in rates] == [("fem-P1", "l2", "FAIL")]

    code, _, _ = cli("patch", "--nodes", "random", "--spacing", "0.25", "--linear-only", "--junit",
                     tmp_path / "patch.xml")
    cases = ET.parse(tmp_path / "patch.xml").getroot().find("testsuite").findall("testcase")
    bad = [c.get("classname") for c in cases if c.find("failure") is not None]
    assert code == 0 and len(cases) > 10 and "patch.rkpm-dni" in bad and "patch.fem-P1" not in bad


def test_a_study_file_given_to_run_and_a_scene_given_to_study_say_so(tmp_path, cli):
    root = Path(__file__).parent.parent
    code, _, err = cli("run", root / "studies" / "patch_tests.toml", "--out", tmp_path / "o")
    assert code == 2 and "is a study file (it has [base] or [sweep]): run it with `meshverify study" in err
    code, _, err = cli("study", root / "scenes" / "fem" / "poisson_sine.toml", "--out", tmp_path / "o")
    assert code == 2 and "is a scene file: run it with `meshverify run" in err


@pytest.mark.slow
def test_parallel_workers_share_the_cores(tmp_path, cli):
    """A 2-job study gives each worker cores // 2 threads (at least 1), so 2 workers never run 2
    threads each on 2 cores (the FEM explicit record says how many its kernels used)."""
    import json
    import os

    study = tmp_path / "t.toml"
    study.write_text('name = "t"\nkind = "run"\nnorms = []\nerror_levels = []\n[base]\n'
                     'problem = { name = "taylor_bar" }\nnodes = { kind = "grid", spacing = 0.64e-3 }\n'
                     'method = { name = "fem", element = "Q1" }\noutputs = { norms = [], vtu = false }\n'
                     'effects = { dynamics = { cfl = 0.9 }, contact = { point = [0.0, 0.0], normal = [0.0, 1.0] } }\n'
                     '[sweep]\nproduct = { "effects.dynamics.t_end" = [1e-6, 2e-6] }\n')
    before = os.environ.get("NUMBA_NUM_THREADS")
    assert cli("study", study, "--out", tmp_path / "o", "--jobs", "2", "--no-progress", "--no-report")[0] == 0
    assert os.environ.get("NUMBA_NUM_THREADS") == before  # the environment is given back
    threads = [json.loads(p.read_text())["dynamics"]["threads"] for p in (tmp_path / "o").glob("runs/*/result.json")]
    assert len(threads) == 2 and all(1 <= t <= max(1, (os.cpu_count() or 1) // 2) for t in threads)
