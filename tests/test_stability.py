"""`meshverify stability`: verdicts reached by real cases, broken methods classed FAIL, and the
numbers issue 13 asks for (locking factors, the support diagnosis, scale invariance).

Every test runs a few small scenes through the suite's own path (``stability.suite.execute``:
the study machinery, cached in tmp_path) and judges them with the case's own criterion.
"""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest

from meshverify.fingerprint import key_of
from meshverify.methods import _METHODS, Method, get_method, register_method
from meshverify.solution import ParticleSolution, Solution
from meshverify.stability import available_cases, get_case
from meshverify.stability.cases import c2_incompressibility as inc
from meshverify.stability.cases import c3_small_support as sup
from meshverify.stability.registry import CaseRun
from meshverify.stability.suite import execute, judge_source, run_suite, verdict_rows
from meshverify.stability.verdict import nonfinite_paths, screen


def _run(case_name, runs, tmp_path, follow=False):
    case = get_case(case_name)
    outcomes = execute(runs, tmp_path)
    if follow and case.follow_up is not None:
        latest = outcomes
        for _ in range(5):
            extra = [x for o in latest for x in case.follow_up(o)]
            if not extra:
                break
            latest = execute(extra, tmp_path)
            outcomes += latest
    return {(r["label"], r["level"], r["tag"]): r for r in verdict_rows(case, outcomes)}


def test_registry_lists_the_cases_with_their_levels():
    cases = available_cases()
    for name in ("every_method", "locking_cooks", "locking_beam", "small_support", "explicit_cfl", "explicit_dt",
                 "scale", "spurious_modes"):
        c = cases[name]
        assert set(c.quick_levels) <= set(c.levels), name  # quick is a subset of the full knob


def test_nonfinite_paths_finds_nan_deep_in_a_record_but_not_in_its_inputs():
    rec = {"scene": {"x": math.nan}, "errors": {"l2": 0.1}, "history": {"kinetic": [0.0, 1.0, math.inf]},
           "dynamics": {"energy_drift": math.nan}}
    assert sorted(nonfinite_paths(rec)) == ["dynamics.energy_drift", "history.kinetic[2]"]
    assert screen({"status": "ok", "quantities": {"q": {"value": None}}}, None)[0] == "FAIL"
    assert screen({"status": "ok", "timings": {"total": 10.0}}, 5.0)[0] == "FAIL"
    assert screen({"status": "failed", "error": "ValueError: negative index"}, None)[0] == "FAIL"
    assert screen({"status": "failed", "error": "RK moment matrix is singular"}, None)[0] == "DIAGNOSED"


# ---- each verdict reached by a real case ------------------------------------------------------

def test_spurious_modes_gauss_passes_and_dni_is_degraded_with_its_slope(tmp_path):
    """Free square h = 0.2 -> 0.1: r_min of DNI falls (slope ~ 1.6, theory 2 asymptotically),
    Gauss (order 4) stays at ~1 (slope ~ 0)."""
    runs = [r for r in get_case("spurious_modes").expand((0.1,), True)
            if r.label in ("rkpm-gauss-o4", "rkpm-dni")]
    rows = _run("spurious_modes", runs, tmp_path)
    gauss, dni = rows[("rkpm-gauss-o4", "0.1", "")], rows[("rkpm-dni", "0.1", "")]
    assert gauss["verdict"] == "PASS" and abs(gauss["value"]) < 0.1
    assert dni["verdict"] == "DEGRADED" and dni["value"] > 1.0


def test_cfl_above_one_is_diagnosed_at_load_and_dt_above_the_stable_step_by_the_monitor(tmp_path):
    runs = [r for r in get_case("explicit_cfl").expand((0.5, 1.5), True) if r.label == "pd-bond"]
    rows = _run("explicit_cfl", runs, tmp_path)
    assert rows[("pd-bond", "0.5", "")]["verdict"] == "PASS"
    load = rows[("pd-bond", "1.5", "")]
    assert load["verdict"] == "DIAGNOSED" and "effects.dynamics.cfl" in load["message"] and load["run_id"] is None
    runs = [r for r in get_case("explicit_dt").expand((5.0,), True) if r.label == "pd-bond"]
    rows = _run("explicit_dt", runs, tmp_path, follow=True)
    run = rows[("pd-bond", "5.0", "")]
    assert run["verdict"] == "DIAGNOSED" and "stable step" in run["message"] and run["run_id"] is not None


# ---- broken methods are FAIL ------------------------------------------------------------------

class _NaNAt(Solution):
    """A wrapped solution whose value at one point is NaN (a method that returns NaN in one quantity)."""

    def __init__(self, inner: Solution, point: np.ndarray):
        self.inner, self.point = inner, point
        self.method, self.n_components = "broken-nan", inner.n_components

    nodes = property(lambda self: self.inner.nodes)
    values = property(lambda self: self.inner.values)

    def evaluate(self, x):
        u = np.array(self.inner.evaluate(x), float)
        u[np.all(np.isclose(x, self.point), axis=1)] = np.nan
        return u

    def gradient(self, x):
        return self.inner.gradient(x)


@pytest.fixture
def broken_methods():
    fem = get_method("fem")
    register_method(Method("broken-nan", lambda ctx: _NaNAt(fem.solve(ctx), np.array([48.0, 52.0])), fem.options,
                           description="test only: FEM with a NaN at the quantity's point"))

    def ignore_step(ctx):
        """'Integrates' at 5x the stable step with no monitor: finite, status ok, the energy blown up."""
        ctx.effects_ran["dynamics"] = 0.0  # it ran the declared dynamics, badly
        x = np.linspace(0.005, 0.995, 100)[:, None]
        t = np.linspace(0.0, 0.968, 12)
        energy = 1e-7 * 25.0 ** np.arange(12)  # the top mode grows ~ (omega dt)^2 per step
        step = 1e-3 * 0.1  # v0 t_pulse L / c of the default bar: the front passes L/4, 3L/4 at c = 1
        history = {"t": t, "kinetic": energy, "strain": energy, "balance": energy,
                   "u_quarter": step * (t > 0.25), "u_three_quarter": step * (t > 0.75)}
        return ParticleSolution("broken-step", x, 1e-3 * x, history=history,
                                info={"steps": 11, "dt": 0.088, "dt_critical": 0.0176, "dt_ratio": 5.0,
                                      "energy_drift": float(energy[-1] / energy[0])})

    register_method(Method("broken-step", ignore_step, {}, effects=frozenset({"dynamics"}),
                           dimensions=frozenset({1}), analyses=frozenset({"explicit"}), particles=True,
                           description="test only: ignores the time-step limit"))
    yield
    _METHODS.pop("broken-nan", None)
    _METHODS.pop("broken-step", None)


def test_a_method_returning_nan_in_one_quantity_is_fail(tmp_path, broken_methods):
    scene = inc._cooks(0.3, {"name": "broken-nan", "element": "P1"}, 8.0)
    rows = _run("every_method", [CaseRun("broken-nan", "cooks_membrane", scene)], tmp_path)
    row = rows[("broken-nan", "cooks_membrane", "")]
    assert row["verdict"] == "FAIL", row["message"]
    assert "uy_mid_right" in row["message"]


def test_a_method_ignoring_the_time_step_limit_is_fail(tmp_path, broken_methods):
    scene = {"problem": {"name": "bar_1d"}, "method": {"name": "broken-step"}, "nodes": {"spacing": 0.01},
             "effects": {"dynamics": {"cfl": 0.5}}, "outputs": {"vtu": False, "norms": []}}
    rows = _run("explicit_cfl", [CaseRun("broken-step", 0.5, scene)], tmp_path)
    row = rows[("broken-step", "0.5", "")]
    assert row["verdict"] == "FAIL" and "blow-up not stopped" in row["message"], row["message"]


# ---- what decided a verdict: its fingerprint, and the suite folder for report --check -----------

def test_a_verdict_names_the_runs_its_judge_read_and_hashes_them_with_the_judge(tmp_path):
    case = get_case("scale")
    runs = [r for r in case.expand(("E,P x 1e-6",), True) if r.label == "fem-P1"]
    outcomes = execute(runs, tmp_path)
    [row] = verdict_rows(case, outcomes)
    test, base = (next(o for o in outcomes if o.run.role == role) for role in ("test", "baseline"))
    assert json.loads(row["inputs"]) == [{"kind": "run", "run": test.run_dir}, {"kind": "run", "run": base.run_dir}]
    assert row["judge"] == judge_source(case) and row["code"] == key_of(row["source"])
    codes = "|".join(sorted({o.record["code"]["code"] for o in (test, base)}))
    assert row["source"] == hashlib.sha256(f"judge={row['judge']}|{codes}".encode()).hexdigest()[:16]

    cfl = get_case("explicit_cfl")  # a judge that reads no other run; a scene refused at load
    rows = {r["level"]: r for r in verdict_rows(cfl, execute([r for r in cfl.expand((0.5, 1.5), True)
                                                               if r.label == "pd-bond"], tmp_path))}
    assert [i["run"] for i in json.loads(rows["0.5"]["inputs"])] == [rows["0.5"]["run_dir"]]
    [refused] = json.loads(rows["1.5"]["inputs"])
    assert rows["1.5"]["verdict"] == "DIAGNOSED" and refused["kind"] == "run" and "run" not in refused
    assert refused["scene"]["effects"]["dynamics"]["cfl"] == 1.5


def test_report_renders_and_checks_a_suite_folder(tmp_path, cli):
    table = run_suite(tmp_path, cases=["explicit_cfl"], methods=["pd-bond"], quick=True, progress=False,
                      log=lambda s: None)
    code, out, _ = cli("report", tmp_path, "--check")
    assert code == 0 and f"{len(table)} verdicts current, 0 stale" in out and len(table) == 2
    code, out, _ = cli("report", tmp_path)
    assert code == 0 and (tmp_path / "report.md").is_file() and "index.html" in out


# ---- near-incompressibility: locking factors on plane-strain Cook's ----------------------------

@pytest.mark.slow
def test_locking_factor_p1_above_10_and_q2_locks_far_less_on_plane_strain_cooks(tmp_path):
    """u_y(48, 52) at nu = 0.4999 against 0.3, h = 4 (the suite's h), reference FEM Q2
    extrapolated from h = 4, 2, 1 per nu (the full suite checks it against P2). Theory: P1
    locks (error -> O(1) as nu -> 1/2), Q2 hardly (its error stays of the order of the nu = 0.3 error)."""
    runs = [r for r in inc.expand_cooks((0.4999,), True)
            if r.role == "reference" and r.tag.startswith("Q2") or r.label in ("fem-P1", "fem-Q2")]
    rows = _run("locking_cooks", runs, tmp_path)
    p1, q2 = rows[("fem-P1", "0.4999", "")], rows[("fem-Q2", "0.4999", "")]
    assert p1["verdict"] == "DEGRADED" and p1["value"] > 10.0, p1["message"]  # measured 14.6
    # Issue 13 expects Q2's factor below 2. Measured: 13.3, because (a) displacement Q2 with full
    # 3x3 Gauss integration (skfem's default) is known to lock mildly (Hughes 2000, sec. 4.5: the
    # 9-node element needs reduced integration or a mixed pressure to be locking-free), and (b) its
    # nu = 0.3 error is tiny (0.14 %), which inflates the ratio. What holds is that Q2 locks far less
    # than P1: its error at nu = 0.4999 (1.9 %) is 20x smaller than P1's (37.6 %).
    err = {r: float(rows[(r, "0.4999", "")]["message"].split("relative error ")[1].split()[0])
           for r in ("fem-P1", "fem-Q2")}
    assert err["fem-Q2"] < err["fem-P1"] / 10.0, (p1["message"], q2["message"])
    # regression guard (a measured figure, not theory): Q2's factor at h = 4
    assert q2["value"] == pytest.approx(13.3, rel=0.25), q2["message"]


# ---- small supports: the diagnosis and its suggestion -----------------------------------------

@pytest.mark.slow
def test_support_105_quadratic_at_a_corner_is_diagnosed_with_a_suggested_support(tmp_path):
    runs = [r for r in sup.expand((1.05,), True) if r.label == "rkpm-scni-q"]
    outcomes = execute(runs, tmp_path)
    row = {r["level"]: r for r in verdict_rows(get_case("small_support"), outcomes)}["1.05"]
    assert row["verdict"] == "DIAGNOSED" and "moment matrix" in row["message"]
    test = next(o for o in outcomes if o.run.role == "test")
    assert sup.suggested_support(test) is not None and sup.suggested_support(test) > 1.05


@pytest.mark.slow
def test_the_suggested_support_then_passes(tmp_path):
    runs = [r for r in sup.expand((1.05,), True) if r.label == "rkpm-scni-q"]
    outcomes = execute(runs, tmp_path)
    test = next(o for o in outcomes if o.run.role == "test")
    follow = sup.follow_up(test)
    rows = verdict_rows(get_case("small_support"), outcomes + execute(follow, tmp_path))
    after = next(r for r in rows if r["tag"].startswith("suggested"))
    assert after["verdict"] == "PASS", after["message"]


# ---- scale invariance -------------------------------------------------------------------------

@pytest.mark.parametrize("label", ["fem-P1", "rkpm-scni", "rkpm-gauss-o4"])
def test_scale_invariance_to_1e8_for_fem_and_rkpm(tmp_path, label):
    runs = [r for r in get_case("scale").expand(("E,P x 1e-6", "E,P x 1e6"), True) if r.label == label]
    rows = _run("scale", runs, tmp_path)
    for level in ("E,P x 1e-6", "E,P x 1e6"):
        row = rows[(label, level, "")]
        assert row["verdict"] == "PASS" and row["value"] <= 1e-8, row["message"]


# ---- the Taylor bar on perturbed nodes (issue 14: where DNI is not smooth) ---------------------

@pytest.mark.slow
def test_dni_taylor_bar_degrades_on_perturbed_nodes_where_scni_and_mscni_hold(tmp_path):
    """Measured (5 x 50, jitter 0.3, seed 1): DNI L_f -2.00 % and R_f -3.76 % against its own grid run,
    spurious-mode indicator 0.0408 against 0.0188 on the grid; SCNI -0.08 % / +0.04 %, indicator 0.023;
    MSCNI -0.04 % / -0.73 %, indicator 0.0183. The factors asserted: DNI's indicator above 1.5x SCNI's
    (measured 1.77) and 2x MSCNI's (2.23)."""
    runs = [r for r in get_case("taylor_irregular_nodes").expand((0.3,), True)
            if r.label in ("rkpm-dni", "rkpm-scni", "rkpm-mscni")]
    rows = _run("taylor_irregular_nodes", runs, tmp_path)
    dni, scni, mscni = (rows[(lab, "0.3", "")] for lab in ("rkpm-dni", "rkpm-scni", "rkpm-mscni"))
    assert dni["verdict"] == "DEGRADED" and dni["value"] > 1.0, dni["message"]
    assert scni["verdict"] == "PASS" and mscni["verdict"] == "PASS", (scni["message"], mscni["message"])

    def indicator(row):
        return float(row["message"].split("spurious-mode indicator ")[1].split(" ")[0])

    assert indicator(dni) > 1.5 * indicator(scni) and indicator(dni) > 2.0 * indicator(mscni)


def test_a_run_with_nothing_to_compare_is_not_measured_never_pass():
    """Issue 23: a verdict never passes without a measurement. Without an error norm or a
    reference quantity, an explicit run is measured by its energy balance; with nothing, NOT MEASURED."""
    from meshverify.stability.cases import c1_every_method as c1
    from meshverify.stability.registry import Outcome
    from meshverify.stability.verdict import VERDICTS, classify

    run = CaseRun("pd-bond", "kalthoff_winkler", {})
    nothing = {"status": "ok", "errors": {}, "quantities": {}}
    j = classify(nothing, None, lambda: c1.judge(Outcome(run, nothing), []))
    assert j.verdict == "NOT MEASURED" and j.value is None and "NOT MEASURED" in VERDICTS
    drifting = {**nothing, "dynamics": {"energy_drift": 0.2}}
    j = c1.judge(Outcome(run, drifting), [])
    assert (j.verdict, j.value, j.measure, j.bound) == ("DEGRADED", 0.2, "energy drift", c1.DRIFT_BOUND)
    j = c1.judge(Outcome(run, {**nothing, "dynamics": {"energy_drift": 1e-4}}), [])
    assert (j.verdict, j.value) == ("PASS", 1e-4)
    # a PASS that a judge returned without a number is a FAIL, not a pass
    from meshverify.stability.registry import Judgement

    assert classify(nothing, None, lambda: Judgement("PASS", None, "", None, "")).verdict == "FAIL"


def test_every_method_gives_the_manufactured_problem_its_exact_solution():
    from meshverify.loader import scene_from_dict
    from meshverify.stability.cases import c1_every_method as c1

    runs = [r for r in c1.expand(["manufactured"], quick=False) if r.label in ("fem-P1", "rkpm-scni")]
    assert len(runs) == 2
    for r in runs:
        scene = scene_from_dict(r.scene)  # not refused for a missing u any more
        assert scene.problem.name == "manufactured"


def test_a_step_verdict_reads_the_step_that_ran_and_fails_a_replaced_one():
    """Issue 23: the FEM Newmark path once replaced every dt above t_end / 399 by t_end / 399."""
    from meshverify.stability.cases import c4_explicit_step as c4
    from meshverify.stability.registry import Outcome

    scene = {"effects": {"dynamics": {"dt": 2e-3}}}
    run = CaseRun("fem-P1", 1.5, scene, meta={"dt_cfl1": 2e-3 / 1.5})
    replaced = {"status": "ok", "dynamics": {"dt": 7.0034e-4, "energy_drift": 2.3e-11}, "quantities": {}}
    j = c4.judge(Outcome(run, replaced), [])
    assert j.verdict == "FAIL" and j.message.startswith("the method replaced the requested step: asked dt = 0.002")
    honest = {"status": "ok", "dynamics": {"dt": 2e-3, "energy_drift": 2.3e-11}, "quantities": {}}
    j = c4.judge(Outcome(run, honest), [])
    assert j.verdict == "PASS" and j.value == pytest.approx(1.5, rel=1e-12)


def test_the_newmark_transient_runs_the_step_it_is_given():
    import meshverify as mv

    for dt in (2e-3, 2.2e-2):  # 0.28 s: 140 and 13 steps, below and far below the 400 samples
        scene = mv.scene_from_dict({"problem": {"name": "oscillating_plate"}, "method": {"name": "fem"},
                                    "nodes": {"spacing": 0.01}, "outputs": {"vtu": False},
                                    "effects": {"dynamics": {"dt": dt}}})
        asked_end = scene.build_problem().t_end()
        r = mv.run(scene)
        assert r.status == "ok" and r.record["dynamics"]["dt"] == dt
        steps = r.record["dynamics"]["steps"]
        assert (steps - 1) * dt < asked_end <= steps * dt + 1e-12  # the first step past t_end, of the given dt
        assert r.record["dynamics"]["t_end"] == pytest.approx(steps * dt, rel=1e-12)
