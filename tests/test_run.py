"""`meshverify run`: the result record's contract, atomic outputs, effects that ran, timings."""

from __future__ import annotations

import json
from pathlib import Path

import meshio
import numpy as np
import pytest

from meshverify.context import PHASES

CONTRACT = {"scene", "method", "n_nodes", "n_dof", "h", "errors", "quantities", "timings", "effects",
            "status", "version"}


def test_run_writes_result_and_fields(base_scene, write_scene, cli, tmp_path):
    scene = {
        "name": "poisson",
        "problem": {"name": "poisson_sine"},
        "nodes": {"kind": "grid", "spacing": 0.125},
        "method": {"name": "fem", "element": "P1"},
        "outputs": {"fields": ["u", "exact", "error", "grad"], "norms": ["l2", "h1", "energy", "max_abs"]},
    }
    out = tmp_path / "out"
    code, stdout, _ = cli("run", write_scene(scene), "--out", out)
    assert code == 0
    assert "errors   l2" in stdout
    record = json.loads((out / "result.json").read_text())
    assert CONTRACT <= set(record)
    assert record["status"] == "ok" and record["method"] == "fem"
    assert record["n_nodes"] == 81 and record["n_dof"] == 81 and record["h"] == 0.125
    assert set(record["errors"]) == {"l2", "h1", "energy", "max_abs"}
    assert 1e-3 < record["errors"]["l2"] < 5e-2  # P1 at h = 1/8: a few percent at most, but not exact
    assert set(PHASES) | {"total"} <= set(record["timings"])
    assert record["timings"]["assemble"] > 0 and record["timings"]["solve"] > 0
    assert record["timings"]["total"] >= sum(record["timings"][p] for p in PHASES) * 0.999
    assert record["effects"] == []
    mesh = meshio.read(out / "fields.vtu")
    assert {"u", "u_exact", "u_error", "grad_u"} <= set(mesh.point_data)
    # nodal error of P1 at the vertices is small against the field's size 1
    assert np.max(np.abs(mesh.point_data["u_error"])) < 0.05
    assert sorted(p.name for p in out.iterdir()) == ["fields.vtu", "result.json"]  # no temporary files


def test_gravity_runs_only_when_declared(base_scene):
    from meshverify.run import run_scene
    from meshverify.scene import scene_from_dict

    plain = run_scene(scene_from_dict(base_scene))
    assert plain["effects"] == [] and "gravity" not in plain["timings"]
    assert plain["quantities"]["tip_deflection"]["reference"] == pytest.approx(0.00890, rel=1e-3)

    base_scene["effects"] = {"gravity": {"g": [0.0, -9.81]}}
    base_scene["material"]["rho"] = 7.8e3
    heavy = run_scene(scene_from_dict(base_scene))
    assert heavy["status"] == "ok"
    assert heavy["effects"] == ["gravity"] and heavy["timings"]["gravity"] > 0
    assert heavy["errors"] == {} and any("gravity" in n for n in heavy["notes"])
    # the beam's own weight: rho g A L = 7.8e3 * 9.81 * 576 adds to the 1000 N tip load, so the
    # tip goes down further
    assert heavy["n_dof"] == plain["n_dof"]


def test_near_incompressible_stays_finite_p1_locks_q2_does_not(base_scene):
    """nu = 0.4999 in plane strain: a hard case that must stay finite. P1 triangles lock (the tip
    deflects 90 % too little: measured L2 error 0.88 at h = 3), Q2 stays within 1e-3."""
    from meshverify.run import run_scene
    from meshverify.scene import scene_from_dict

    base_scene["material"].update(nu=0.4999, plane="strain")
    base_scene["nodes"]["spacing"] = 3.0
    p1 = run_scene(scene_from_dict(base_scene))
    assert p1["status"] == "ok" and np.isfinite(p1["errors"]["l2"])
    assert p1["errors"]["l2"] > 0.5 and p1["quantities"]["tip_deflection"]["rel_error"] > 0.5
    base_scene["method"]["element"] = "Q2"
    q2 = run_scene(scene_from_dict(base_scene))
    assert q2["quantities"]["tip_deflection"]["rel_error"] < 1e-3 and q2["errors"]["l2"] < 1e-3


def test_two_clocks_split_the_run_and_add_up_to_its_total():
    from meshverify.loader import scene_from_dict
    from meshverify.run import run_scene

    record = run_scene(scene_from_dict({"problem": {"name": "timoshenko_beam"}, "method": {"name": "rkpm"},
                                        "nodes": {"spacing": 2.0}, "outputs": {"vtu": False}}))
    cost, total = record["cost"], record["timings"]["total"]
    assert cost["t_solution"] > 0 and cost["t_verify"] > 0 and cost["t_compile"] >= 0
    # the rest of the total is the bookkeeping around the two clocks (loading the problem, the record)
    rest = total - (cost["t_solution"] + cost["t_verify"] + cost["t_compile"])
    assert 0 <= rest < 0.05 * total + 0.05
    # the verification is timed apart: the post phase is in t_verify, not in t_solution
    assert cost["t_verify"] >= record["timings"]["post"] - 1e-9 - cost["t_compile"]


@pytest.mark.skipif(not Path("/proc/self/clear_refs").exists(), reason="the per-run peak needs Linux's clear_refs")
def test_peak_memory_is_the_runs_own_not_the_processes():
    """The peak of a run is reset at its start: an earlier 400 MB peak of the process does not show,
    the run's own 160 MB array does (issue 14: memory per run)."""
    from meshverify.run import _PeakMemory

    big = np.ones(50_000_000)  # 400 MB, touched
    del big
    memory = _PeakMemory()
    own = np.ones(20_000_000)  # 160 MB
    del own
    m = memory.megabytes()
    added = m["peak_rss_mb"] - m["rss_start_mb"]
    assert m["peak_rss_scope"] == "run" and 150 < added < 300, m


def test_a_run_records_its_peak_memory():
    from meshverify.loader import scene_from_dict
    from meshverify.run import run_scene

    cost = run_scene(scene_from_dict({"problem": {"name": "poisson_sine"}, "method": {"name": "fem"},
                                      "nodes": {"spacing": 0.1}, "outputs": {"vtu": False}}))["cost"]
    assert 0 < cost["rss_start_mb"] <= cost["peak_rss_mb"] < 4096


def test_rkpm_under_gravity_bends_the_beam_as_fem_does():
    """The gravity effect in RKPM, numerically (issue 11, item 7): the Timoshenko cantilever (P = 0)
    under its own weight rho g = 1000 per unit volume sags at the tip by the FEM P2 amount within 1 %
    (measured at h = 0.75: SCNI +0.43 %, Gauss +0.02 %, MSCNI +0.14 %), and FEM P2 agrees with beam
    theory, w L^4 / (8 E I) + w L^2 / (2 kappa G A) = 1.843 + 0.120 = 1.963 (w = rho g D, kappa = 5/6),
    within 1 % (measured 1.951: the problem's end support is not an ideal clamp)."""
    from meshverify.loader import scene_from_dict
    from meshverify.run import run_scene_with_solution

    def tip(method: dict) -> float:
        record, solution = run_scene_with_solution(scene_from_dict({
            "problem": {"name": "timoshenko_beam", "P": 0.0}, "method": method,
            "material": {"E": 3.0e7, "nu": 0.3, "rho": 1.0, "plane": "stress"}, "nodes": {"spacing": 0.75},
            "effects": {"gravity": {"g": [0.0, -1000.0]}}, "outputs": {"vtu": False}}))
        assert record["status"] == "ok" and record["effects"] == ["gravity"]
        return float(solution.evaluate(np.array([[48.0, 0.0]]))[0, 1])

    fem = tip({"name": "fem", "element": "P2"})
    E, nu, L, D, w = 3.0e7, 0.3, 48.0, 12.0, 1000.0 * 12.0
    theory = w * L**4 / (8 * E * D**3 / 12) + w * L**2 / (2 * 5 / 6 * E / (2 * (1 + nu)) * D)
    assert abs(-fem / theory - 1) < 0.01
    for integration in ("scni", "gauss", "mscni"):
        assert abs(tip({"name": "rkpm", "integration": integration}) / fem - 1) < 0.01, integration
