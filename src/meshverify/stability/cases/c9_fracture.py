"""Fracture: a peridynamic centre crack against Griffith (issue 13, case 8).

Hard because the failure load of a bond-breaking model depends on the horizon delta = m dx and on
the resolution: with the critical stretch s0 = sqrt(4 pi G0 / (9 E delta)) (plane stress) the
energy to break the bonds across a unit of crack is G0 only for a full horizon, and the crack tip
is resolved by a few particles. Plate 1 x 2 with a centre crack 2a = 0.4 under remote tension,
sequentially linear bond breaking (``effects.fracture``); the reference is Griffith's
sigma_c = sqrt(E G0 / (pi a)) with the finite-width factor (``problems/plate_center_crack.py``).

Knob: dx = 0.05, 0.04, 0.02 (quick: 0.05, 0.04), for horizon ratios m = 3 and 4. Criterion: the
failure stress (the largest remote stress of the break sequence) within 15 % of Griffith: PASS;
otherwise DEGRADED with the relative error. The damage field is written to fields.vtu, not to the
record, so its bounds are not judged here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..registry import Case, CaseRun, Judgement, Outcome, register_case

BOUND = 0.15
LEVELS = (0.05, 0.04, 0.02)
QUICK = (0.05, 0.04)
G0 = 1.0e-5


def expand(levels: Sequence[float], quick: bool) -> list[CaseRun]:
    return [CaseRun(f"pd-bond-m{m:g}", float(dx),
                    {"problem": {"name": "plate_center_crack", "G0": G0},
                     "method": {"name": "pd", "model": "bond", "horizon_ratio": m},
                     "nodes": {"spacing": float(dx)}, "effects": {"fracture": {"G0": G0}},
                     "outputs": {"vtu": False, "norms": []}}, budget=900.0)
            for m in (3.0, 4.0) for dx in levels]


def judge(o: Outcome, outcomes: list[Outcome]) -> Judgement:
    q = (o.record.get("quantities") or {}).get("failure_stress")
    if not q:
        return Judgement("FAIL", math.nan, "error", BOUND, "fracture run ok without its failure stress")
    err = abs(float(q["rel_error"]))
    first = (o.record.get("quantities") or {}).get("first_break_stress") or {}
    msg = (f"failure stress {q['value']:.4g} against Griffith {q['reference']:.4g}: relative error {err:.3g}"
           + (f"; first break at {first['value'] / first['reference']:.3g} sigma_c" if first else ""))
    return Judgement("PASS" if err <= BOUND else "DEGRADED", err, "error", BOUND, msg)


register_case(Case(
    name="fracture", title="Fracture: PD centre crack against Griffith",
    hard="the failure load depends on the horizon and on how many particles resolve the crack tip",
    knob="dx", levels=LEVELS, quick_levels=QUICK,
    criterion=f"failure stress within {BOUND:g} (relative) of Griffith with the finite-width factor: PASS, else "
              "DEGRADED; bond-based PD, horizon ratio 3 and 4",
    expand=expand, judge=judge, measure="error", duration="full: about 2 min; --quick: 20 s"))
