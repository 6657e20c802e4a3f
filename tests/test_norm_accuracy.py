"""The error norms' own accuracy (issue 12): the default rule (8 x 9 Gauss points on sub-cells of h)
against the same rule on sub-cells of h/2, on RKPM and FEM runs of the Timoshenko beam."""

import numpy as np
import pytest

from meshverify.geometry import _cell_rule
from meshverify.loader import scene_from_dict
from meshverify.norms import QUAD_ORDER, error_norms
from meshverify.run import run_scene_with_solution

NORMS = ("l2", "h1", "energy")


def _solved(method: dict, h: float):
    scene = scene_from_dict({"problem": {"name": "timoshenko_beam"}, "nodes": {"kind": "grid", "spacing": h},
                             "method": method, "outputs": {"norms": [], "vtu": False}})
    record, solution = run_scene_with_solution(scene)
    assert record["status"] == "ok"
    from meshverify.problems import make_problem

    return make_problem("timoshenko_beam"), solution


def _deviation(problem, solution, h: float, quadrature=None) -> dict[str, float]:
    """|norm(default rule) - norm(rule on h/2)| / norm(rule on h/2) per norm."""
    a = error_norms(problem, solution, h, NORMS, quadrature=quadrature)
    b = error_norms(problem, solution, h, NORMS, quadrature=problem.domain.quadrature(h / 2, QUAD_ORDER))
    return {k: abs(a[k] - b[k]) / b[k] for k in NORMS}


@pytest.mark.parametrize(("method", "bound"), [
    ({"name": "rkpm", "integration": "scni"}, 1e-4),           # measured 2.0e-6 in energy
    ({"name": "rkpm", "integration": "gauss", "order": 4}, 1e-3),  # measured 8.7e-5 at h = 0.5
    ({"name": "fem", "element": "Q2"}, 1e-9),                   # cells aligned with the elements: round-off
])
def test_norms_agree_with_a_doubled_quadrature(method, bound):
    problem, solution = _solved(method, 1.0)
    dev = _deviation(problem, solution, 1.0)
    assert max(dev.values()) < bound, dev


def test_triangle_fem_norm_accuracy_is_limited_by_the_gradient_jump():
    """P2 triangles: the gradient jumps across every cell diagonal. The 8 x 9 rule has no point on a
    diagonal and is within 1.5e-3 in energy (measured 1.0e-3: a regression guard); a symmetric
    5 x 5 rule puts 5 points per cell on the jump and is off by more than 1e-2 (the rule it replaced)."""
    problem, solution = _solved({"name": "fem", "element": "P2"}, 1.0)
    assert _deviation(problem, solution, 1.0)["energy"] < 1.5e-3
    ns, nt = problem.domain.counts(1.0)
    s, t, w = _cell_rule(np.linspace(0, 1, ns + 1), np.linspace(0, 1, nt + 1), 5)
    x, det = problem.domain.map(s, t)
    assert _deviation(problem, solution, 1.0, quadrature=(x, w * det))["energy"] > 1e-2


def _beam_errors(integration: str, h: float) -> dict:
    scene = scene_from_dict({"problem": {"name": "timoshenko_beam"},
                             "nodes": {"kind": "perturbed", "jitter": 0.2, "seed": 1, "spacing": h},
                             "method": {"name": "rkpm", "integration": integration},
                             "outputs": {"norms": ["energy", "energy_smoothed"], "vtu": False}})
    record, _ = run_scene_with_solution(scene)
    assert record["status"] == "ok", record.get("error")
    return record["errors"]


@pytest.mark.slow
def test_scni_converges_at_rate_one_in_its_own_smoothed_strain_energy():
    """Issue 11 item 2: on perturbed nodes (jitter 0.2) SCNI's raw-gradient energy error is
    pre-asymptotic (halvings 0.50, 0.47 over h = 2 .. 0.5: a regression guard), while the energy of
    its own smoothed strain, the norm its stiffness is built from, converges at the theory's rate 1
    (linear basis) from the start (halvings 1.12, 0.86; 1.01 from 0.5 to 0.25)."""
    hs = [2.0, 1.0, 0.5]
    errs = [_beam_errors("scni", h) for h in hs]
    smoothed = np.polyfit(np.log(hs), np.log([e["energy_smoothed"] for e in errs]), 1)[0]
    raw = np.polyfit(np.log(hs), np.log([e["energy"] for e in errs]), 1)[0]
    assert abs(smoothed - 1.0) < 0.2 and raw < 0.7, (smoothed, raw)
    assert all(e["energy_smoothed"] < e["energy"] / 2 for e in errs)


def test_energy_smoothed_is_reported_by_smoothed_schemes_only_and_exact_on_the_patch():
    assert "energy_smoothed" not in _beam_errors("gauss", 4.0)
    scene = scene_from_dict({"problem": {"name": "patch_linear"}, "nodes": {"kind": "perturbed", "spacing": 0.25},
                             "method": {"name": "rkpm", "integration": "scni"},
                             "outputs": {"norms": ["energy_smoothed", "l2"], "vtu": False}})
    record, _ = run_scene_with_solution(scene)
    assert record["errors"]["energy_smoothed"] < 1e-10 and record["errors"]["l2"] < 1e-10
