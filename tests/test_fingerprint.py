"""Runs keyed on what computed them (issue 11, item 1): a record computed by other code is not
reused, `meshverify report --check` lists it as stale, and a stub record is never trusted."""

from __future__ import annotations

import json

from meshverify.fingerprint import code_fingerprint
from meshverify.studies import run_study, stale_runs, study_from_dict

TINY = {"name": "tiny", "description": "two FEM runs", "duration": "seconds", "norms": ["l2"],
        "base": {"problem": {"name": "poisson_sine"}, "method": {"name": "fem"}, "outputs": {"vtu": False}},
        "sweep": {"product": {"nodes.spacing": [0.5, 0.25]}}}


def test_the_fingerprint_hashes_the_source_and_the_libraries():
    fp = code_fingerprint()
    assert len(fp["code"]) == 16 and len(fp["key"]) == 16
    assert {"numpy", "scipy", "scikit-fem", "numba"} <= set(fp["dependencies"])


def test_a_record_of_other_code_is_stale_and_recomputed(tmp_path, cli):
    study = study_from_dict(TINY)
    first = run_study(study, tmp_path, progress=False)
    assert first["ran"] == 2 and set(first["table"]["code"]) == {code_fingerprint()["key"]}
    code, out, _ = cli("report", tmp_path, "--check")
    assert code == 0 and "2 runs current, 0 stale" in out

    # one record as if computed by an older version of the code, one replaced by a stub
    path = tmp_path / "runs" / study.runs[0].key / "result.json"
    record = json.loads(path.read_text())
    record["code"] = {**record["code"], "key": "0" * 16, "code": "older"}
    path.write_text(json.dumps(record))
    (tmp_path / "runs" / study.runs[1].key / "result.json").write_text(json.dumps({"version": "0.1.0",
                                                                                   "status": "ok"}))
    res = stale_runs(tmp_path)
    assert [r for r, _ in res["stale"]] == [study.runs[0].key, study.runs[1].key]
    assert "computed by code older" in res["stale"][0][1] and "no well-formed" in res["stale"][1][1]
    code, out, _ = cli("report", tmp_path, "--check")
    assert code == 1 and "0 runs current, 2 stale" in out

    again = run_study(study, tmp_path, progress=False)
    assert (again["ran"], again["cached"]) == (2, 0)  # both recomputed, in place
    assert stale_runs(tmp_path)["stale"] == []
