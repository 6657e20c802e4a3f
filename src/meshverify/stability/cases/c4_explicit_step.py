"""Explicit runs at and above the stable time step (issue 13, case 7).

Hard because central-difference / velocity-Verlet integration is stable only for
dt <= dt_crit = 2 / omega_max (Belytschko, Liu & Moran 2000, sec. 6.3): above it the highest
mode grows by a factor of order (omega dt)^2 per step, and without a monitor the run emits NaNs.
Two ways to ask for a step, two cases:

- ``explicit_cfl``: ``effects.dynamics.cfl`` = 0.5, 0.9, 1.01, 1.5, 5. The loader bounds cfl to
  (0, 1], so cfl > 1 is refused at load (DIAGNOSED at load).
- ``explicit_dt``: ``effects.dynamics.dt`` = ratio x the step at cfl = 1 of the same model
  (read from the run at cfl 0.5 of the same scene, its "baseline"), ratio = 0.5 ... 5: the loader
  cannot know the stable step, so the shared integrator refuses a fixed step above the model's
  stable step before the first step (DIAGNOSED), and its stability monitor stops whatever grows
  later (a stable step that shrinks as the body deforms).

Runs: SPH total-Lagrangian and bond-based PD on the 1D bar (end pulse, wave speed), LPS on the
oscillating plate (period), FEM P1 dynamics on the oscillating plate. Criterion of a run that
finished: energy-balance drift (``dynamics.energy_drift``, max |H - H_0| / max(K + U)) above 1
with status ok is an energy blow-up nobody stopped: FAIL; dt above the stable step (ratio > 1)
with a bounded drift: DEGRADED (the stable-step estimate is conservative by at least that ratio, or
the run was too short for the unstable mode to grow from round-off); drift above 5 %: DEGRADED;
otherwise PASS. The number is the step that ran (from the record) over the stable step; a run
whose recorded step differs from the requested ``effects.dynamics.dt`` replaced it: FAIL. An
implicit integrator (FEM: Newmark average acceleration, no stable step) PASSes a fixed step with a
drift below 5 %, the number its step over the cfl = 1 step of the baseline and the period error
stated (it grows with the step); its step does not follow ``cfl``, so the cfl case is NOT
MEASURED for it (the runs at every cfl are the same run).
"""

from __future__ import annotations

from collections.abc import Sequence

from ..registry import Case, CaseRun, Judgement, Outcome, register_case
from ._common import usable

LEVELS = (0.5, 0.9, 1.01, 1.5, 5.0)
QUICK = (0.9, 1.01)  # the mildest on each side of the stable step (the mildest two would both be below it)
DRIFT_DEGRADED, DRIFT_BLOWUP = 0.05, 1.0
BASE_CFL = 0.5

#: label -> (problem, method table, material, spacing)
MODELS = {
    "sph-tl": ("bar_1d", {"name": "sph"}, None, 0.01),
    "pd-bond": ("bar_1d", {"name": "pd", "model": "bond"}, None, 0.01),
    "pd-lps": ("oscillating_plate", {"name": "pd", "model": "lps"}, None, 0.005),
    "fem-P1": ("oscillating_plate", {"name": "fem", "element": "P1"}, None, 0.005),
}


def _scene(label: str, dynamics: dict) -> dict:
    problem, method, material, spacing = MODELS[label]
    d = {"problem": {"name": problem}, "method": dict(method), "nodes": {"kind": "grid", "spacing": spacing},
         "effects": {"dynamics": dynamics}, "outputs": {"vtu": False, "norms": []}}
    if material:
        d["material"] = dict(material)
    return d


def expand_cfl(levels: Sequence[float], quick: bool) -> list[CaseRun]:
    return [CaseRun(label, float(c), _scene(label, {"cfl": float(c)}), budget=600.0) for label in MODELS
            for c in levels]


def expand_dt(levels: Sequence[float], quick: bool) -> list[CaseRun]:
    return [CaseRun(label, BASE_CFL, _scene(label, {"cfl": BASE_CFL}), role="baseline", budget=600.0,
                    meta={"levels": tuple(float(v) for v in levels)}) for label in MODELS]


def follow_dt(o: Outcome) -> list[CaseRun]:
    """From the baseline at cfl 0.5: the runs at dt = ratio x (its dt / 0.5)."""
    if o.run.role != "baseline" or not usable(o):
        return []
    dt1 = float(o.record["dynamics"]["dt"]) / BASE_CFL
    return [CaseRun(o.run.label, r, _scene(o.run.label, {"dt": r * dt1}), budget=600.0, meta={"dt_cfl1": dt1})
            for r in o.run.meta["levels"]]


def judge(o: Outcome, outcomes: list[Outcome]) -> Judgement:
    dyn = o.record.get("dynamics") or {}
    drift = dyn.get("energy_drift")
    asked = ((o.run.scene.get("effects") or {}).get("dynamics") or {}).get("dt")
    ran = dyn.get("dt")
    if asked is not None and (ran is None or abs(float(ran) - float(asked)) > 1e-12 * float(asked)):
        return Judgement("FAIL", None if ran is None else float(ran) / float(asked), "dt ran / dt asked", 1.0,
                         f"the method replaced the requested step: asked dt = {float(asked):.6g}, the run recorded "
                         f"dt = {ran if ran is None else f'{float(ran):.6g}'}")
    implicit = dyn.get("dt_ratio") is None and not dyn.get("dt_critical")
    if not implicit:
        ratio, how = (float(dyn["dt_ratio"]) if dyn.get("dt_ratio") is not None
                      else float(ran) / float(dyn["dt_critical"])), "dt / dt_stable (the step that ran)"
    elif asked is not None and o.run.meta.get("dt_cfl1"):
        ratio, how = float(ran) / float(o.run.meta["dt_cfl1"]), ("dt that ran / the baseline's cfl = 1 step "
                                                                "(implicit Newmark: no stable step)")
    else:  # the implicit step does not follow cfl: the runs at every cfl are one run
        return Judgement("NOT MEASURED", None, "", None,
                         f"implicit integrator: its step does not follow cfl (dt = {float(ran):.4g}, "
                         f"{dyn.get('dt_source', 'its own rule')}), so this cfl level asks nothing of it")
    q = "; ".join(f"{k} rel. error {v['rel_error']:.3g}" for k, v in (o.record.get("quantities") or {}).items()
                  if v.get("rel_error") is not None)
    facts = f"{how} = {ratio:.3g}, energy drift {drift if drift is None else f'{drift:.3g}'}" + (f"; {q}" if q else "")
    if drift is None:
        return Judgement("FAIL", ratio, "dt ratio", None, "explicit run ok without an energy balance: " + facts)
    if drift > DRIFT_BLOWUP:
        return Judgement("FAIL", ratio, "dt ratio", 1.0, "energy blow-up not stopped (status ok): " + facts)
    if implicit and drift <= DRIFT_DEGRADED:
        return Judgement("PASS", ratio, "dt ratio", None, "implicit integrator, stable at any step (its period "
                         "error grows with the step): " + facts)
    if ratio > 1.0:
        return Judgement("DEGRADED", ratio, "dt ratio", 1.0, "ran above the stable step with a bounded energy "
                         "balance (a conservative stable-step estimate, or an implicit integrator): " + facts)
    if drift > DRIFT_DEGRADED:
        return Judgement("DEGRADED", ratio, "dt ratio", 1.0, f"energy drift above {DRIFT_DEGRADED:g}: " + facts)
    return Judgement("PASS", ratio, "dt ratio", 1.0, facts)


_CRIT = (f"status ok with energy drift > {DRIFT_BLOWUP:g}: FAIL (blow-up not stopped); ok above the stable step or "
         f"with drift > {DRIFT_DEGRADED:g}: DEGRADED; ok below it: PASS; stopped by the monitor or refused: DIAGNOSED")

register_case(Case(
    name="explicit_cfl", title="Explicit runs: effects.dynamics.cfl at and above 1",
    hard="velocity Verlet is unstable above dt_crit = 2 / omega_max",
    knob="cfl", levels=LEVELS, quick_levels=QUICK, criterion=_CRIT + "; cfl > 1 is refused at load",
    expand=expand_cfl, judge=judge, measure="dt ratio", duration="full: about 1 min; --quick: 30 s"))

register_case(Case(
    name="explicit_dt", title="Explicit runs: effects.dynamics.dt = ratio x the stable step",
    hard="a fixed step above dt_crit: only the model, not the loader, knows the stable step",
    knob="dt ratio", levels=LEVELS, quick_levels=QUICK,
    criterion=_CRIT + "; dt = ratio x (dt of the cfl 0.5 run / 0.5)",
    expand=expand_dt, judge=judge, follow_up=follow_dt, measure="dt ratio",
    duration="full: about 1 min; --quick: 30 s"))

