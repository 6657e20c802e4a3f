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
