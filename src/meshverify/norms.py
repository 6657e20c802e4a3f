"""Error norms, the same code for every method.

All Galerkin norms are computed on the domain's own fine quadrature (``Domain.quadrature(h,
QUAD_ORDER)``: sub-cells of about the nodal spacing h along each side on the exact geometry, 8 x 9
Gauss points each), never on a method's nodes or cells, so two methods at the same h are measured by
the same rule. Why 8 x 9 (issue 12; `tests/test_norm_accuracy.py`, against the same rule on
sub-cells of h/2): the RK error field is not smooth at the scale of h (the window's breaks at r = a/2
and a), and 5 x 5 points were off by 1.1e-2 (Gauss-o4 RKPM) and 1.5e-2 (DNI) where 8 x 9 are within
1e-4; a triangle mesh's gradient jumps across the cell diagonals, where a symmetric n x n rule puts
n points (one-sided values: 4e-2 off for P2), while 8 x 9 puts none (P2 on the beam 1.0e-3 in energy,
3e-3 in H1; P1 up to 1.7e-2 in energy: a jump integrated by a smooth rule; Q elements, aligned with
the cells, to round-off). With e = u - u_h:

    l2      = ||e||_L2 / ||u||_L2
    h1      = |e|_H1 / |u|_H1                       (seminorm, ||grad e||_L2)
    energy  = sqrt(a(e, e)) / sqrt(a(u, u))         (a = int eps:sigma for elasticity; = h1 for Poisson)
    max_abs = max over the quadrature points of |e(x)|   (absolute, Euclidean over components)
    nodal   = sqrt(sum_I V_I |e(x_I)|^2) / sqrt(sum_I V_I |u(x_I)|^2)   (particle methods)
    energy_smoothed = sqrt(a~(e, e)) / sqrt(a~(u, u)), a~(v, v) = sum_L A_L W(grad~ v(L))   (smoothed schemes)

``energy_smoothed`` is the energy of a smoothed nodal integration's own strain (SCNI, MSCNI): W the
strain energy density (|g|^2 for Poisson), grad~ v(L) = (1/A_L) oint_{dOmega_L} v n the gradient
smoothed over cell L, applied alike to u_h and to the exact u (``Solution.smoothed_gradient``). It
is the norm the SCNI stiffness is built from, so it shows what SCNI converges in where the raw RK
gradient (h1, energy) is still pre-asymptotic: the odd-even pattern that the smoothing cannot see
(Puso et al. 2008) counts in the raw norms and not in this one. Methods without smoothing do not
report it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np

from .problem import Problem
from .solution import Solution

__all__ = ["integrate", "l2_norm", "error_norms", "nodal_error", "PATCH_TOL"]

#: a patch test passes when the relative L2 and max errors are below this (round-off level)
PATCH_TOL = 1e-10

#: Gauss points per sub-cell along s (and QUAD_ORDER + 1 along t): see the module doc
QUAD_ORDER = 8


def integrate(f: Callable[[np.ndarray], np.ndarray], points: np.ndarray, weights: np.ndarray) -> float:
    """sum_q w_q f(x_q) for a scalar field f: (nq, 2) -> (nq,)."""
    return float(np.dot(weights, f(points)))


def l2_norm(values: np.ndarray, weights: np.ndarray) -> float:
    """sqrt(sum_q w_q |v_q|^2) for values of shape (nq,), (nq, c) or (nq, c, d)."""
    v = np.asarray(values).reshape(len(weights), -1)
    return float(np.sqrt(np.dot(weights, np.sum(v * v, axis=1))))


def _ratio(num: float, den: float) -> float:
    return num / den if den > 0 else num


def error_norms(
    problem: Problem,
    solution: Solution,
    h: float,
    norms: Iterable[str] = ("l2", "h1", "energy", "max_abs"),
    quadrature: tuple[np.ndarray, np.ndarray] | None = None,
    chunk: int = 200_000,
) -> dict[str, float]:
    """Relative errors of ``solution`` against the problem's exact field (formulas in the module doc).

    ``quadrature`` overrides the domain's rule (points (nq, 2), weights (nq,)); evaluation is
    chunked so that a million quadrature points stay within memory.
    """
    norms = [n for n in norms if n != "nodal"]
    if not norms:
        return {}
    out: dict[str, float] = {}
    if "energy_smoothed" in norms:
        smoothed = solution.smoothed_gradient()
        if smoothed is not None:
            out["energy_smoothed"] = _smoothed_energy(problem, smoothed)
        norms = [n for n in norms if n != "energy_smoothed"]
        if not norms:
            return out
    x, w = quadrature if quadrature is not None else problem.domain.quadrature(h, QUAD_ORDER)
    sums = dict.fromkeys(("e0", "u0", "e1", "u1", "ea", "ua"), 0.0)
    max_abs = 0.0
    need_grad = any(n in norms for n in ("h1", "energy"))
    for start in range(0, len(x), chunk):
        xs, ws = x[start:start + chunk], w[start:start + chunk]
        u = problem.exact_u(xs)
        if need_grad:
            uh, gh = solution.evaluate_and_gradient(xs)
        else:
            uh = solution.evaluate(xs)
        e = u - uh
        sums["e0"] += float(np.dot(ws, np.sum(e * e, axis=1)))
        sums["u0"] += float(np.dot(ws, np.sum(u * u, axis=1)))
        max_abs = max(max_abs, float(np.max(np.linalg.norm(e, axis=1))))
        if need_grad:
            g = problem.exact_grad(xs)
            ge = g - gh
            sums["e1"] += float(np.dot(ws, np.sum(ge * ge, axis=(1, 2))))
            sums["u1"] += float(np.dot(ws, np.sum(g * g, axis=(1, 2))))
            if problem.kind == "elasticity":
                sums["ea"] += float(np.dot(ws, problem.material.energy_density(ge)))
                sums["ua"] += float(np.dot(ws, problem.material.energy_density(g)))
            else:
                sums["ea"], sums["ua"] = sums["e1"], sums["u1"]
    if "l2" in norms:
        out["l2"] = _ratio(np.sqrt(sums["e0"]), np.sqrt(sums["u0"]))
    if "h1" in norms:
        out["h1"] = _ratio(np.sqrt(sums["e1"]), np.sqrt(sums["u1"]))
    if "energy" in norms:
        out["energy"] = _ratio(np.sqrt(sums["ea"]), np.sqrt(sums["ua"]))
    if "max_abs" in norms:
        out["max_abs"] = max_abs
    return out


def _smoothed_energy(problem: Problem, sg) -> float:
    """``energy_smoothed`` of the module doc from a ``SmoothedGradient``."""
    u = problem.exact_u(sg.points)  # (q, ncomp)
    g = np.stack([sg.Sx @ u, sg.Sy @ u], axis=2)  # (n, ncomp, 2): the exact field smoothed alike
    ge = g - sg.grad_h
    if problem.kind == "elasticity":
        density = problem.material.energy_density
        num, den = np.dot(sg.areas, density(ge)), np.dot(sg.areas, density(g))
    else:
        num, den = np.dot(sg.areas, np.sum(ge * ge, axis=(1, 2))), np.dot(sg.areas, np.sum(g * g, axis=(1, 2)))
    return _ratio(float(np.sqrt(num)), float(np.sqrt(den)))


def nodal_error(problem: Problem, points: np.ndarray, values: np.ndarray, volumes: np.ndarray) -> float:
    """Volume-weighted relative nodal error of particle values (n, ncomp) at ``points`` (n, 2)."""
    u = problem.exact_u(points)
    e = u - values
    return _ratio(l2_norm(e, volumes), l2_norm(u, volumes))
