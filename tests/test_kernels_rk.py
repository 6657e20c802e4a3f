"""Kernels integrate to one; RK shape functions reproduce polynomials with exact derivatives."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from meshverify.errors import SolveError
from meshverify.geometry import QuadDomain
from meshverify.kernels import SPH_KERNELS, WINDOWS, sph_kernel, sph_support
from meshverify.neighbors import find_pairs
from meshverify.nodes import make_nodes
from meshverify.rk import monomial_exponents, rk_shape_functions


@pytest.mark.parametrize("name", SPH_KERNELS)
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_sph_kernel_has_unit_integral_and_exact_derivative(name, dim):
    h = 0.7
    measure = {1: lambda r: 2.0, 2: lambda r: 2 * np.pi * r, 3: lambda r: 4 * np.pi * r * r}[dim]
    total = quad(lambda r: measure(r) * sph_kernel(name, np.array([r]), h, dim)[0][0], 0, sph_support(name) * h,
                 points=[h, 2 * h], epsabs=1e-13)[0]
    assert total == pytest.approx(1.0, abs=1e-10)
    r = np.array([0.3, 0.9, 1.5]) * h
    fd = (sph_kernel(name, r + 1e-6, h, dim)[0] - sph_kernel(name, r - 1e-6, h, dim)[0]) / 2e-6
    assert np.allclose(fd, sph_kernel(name, r, h, dim)[1], rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("name", list(WINDOWS))
def test_rk_windows_vanish_at_the_support_with_exact_derivative(name):
    f = WINDOWS[name]
    z = np.array([0.1, 0.45, 0.55, 0.9])
    assert f(np.array([1.0]))[0][0] == 0.0 and f(np.array([0.999999]))[0][0] < 1e-12
    assert np.allclose((f(z + 1e-7)[0] - f(z - 1e-7)[0]) / 2e-7, f(z)[1], rtol=1e-6)


def test_pair_list_matches_brute_force():
    rng = np.random.default_rng(0)
    x, n = rng.random((300, 2)), rng.random((200, 2))
    radius = rng.uniform(0.05, 0.15, 200)
    p = find_pairs(x, n, radius)
    d = np.linalg.norm(x[:, None] - n[None], axis=2)
    assert p.rows.size == int((d < radius[None]).sum())
    assert np.allclose(p.dist, d[p.rows, p.cols]) and np.all(np.diff(p.rows) >= 0)


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("window_name", list(WINDOWS))
def test_reproducing_conditions_on_random_nodes(order, window_name):
    ns = make_nodes(QuadDomain.box(0, 1, 0, 1), "random", 0.1, seed=2)
    x = np.random.default_rng(1).random((400, 2))
    shape = rk_shape_functions(x, ns.points, (order + 1.5) * 0.1, order, window_name)
    Phi = shape.matrix()
    Dx, Dy = shape.gradient_matrices()
    for p, q in monomial_exponents(order):
        f = ns.points[:, 0] ** p * ns.points[:, 1] ** q
        exact = x[:, 0] ** p * x[:, 1] ** q
        dx = p * x[:, 0] ** max(p - 1, 0) * x[:, 1] ** q
        dy = q * x[:, 0] ** p * x[:, 1] ** max(q - 1, 0)
        assert np.abs(Phi @ f - exact).max() < 1e-12
        assert np.abs(Dx @ f - dx).max() < 1e-12 and np.abs(Dy @ f - dy).max() < 1e-12


def test_rk_derivatives_match_central_differences():
    ns = make_nodes(QuadDomain.box(0, 1, 0, 1), "perturbed", 0.1, jitter=0.3, seed=5)
    x = np.random.default_rng(3).uniform(0.05, 0.95, (200, 2))
    a = 0.25
    D = rk_shape_functions(x, ns.points, a, 2).gradient_matrices()
    e = 1e-6
    for k in range(2):
        step = np.zeros(2)
        step[k] = e
        fd = (rk_shape_functions(x + step, ns.points, a, 2, derivatives=False).matrix()
              - rk_shape_functions(x - step, ns.points, a, 2, derivatives=False).matrix()) / (2 * e)
        assert abs(fd - D[k]).max() < 1e-6


def test_too_small_support_is_diagnosed():
    ns = make_nodes(QuadDomain.box(0, 1, 0, 1), "grid", 0.1)
    with pytest.raises(SolveError, match=r"RK moment matrix is singular .* at point \(.*\): \d+ neighbours within "
                                         r"the support \(order 2 needs at least 6 .*\), condition number .* it works"
                                         r" at every point with supports scaled by"):
        rk_shape_functions(np.array([[0.0, 0.0], [0.5, 0.5]]), ns.points, 0.15, 2)


@pytest.mark.parametrize("support", [0.5, 0.05, 0.01])
def test_the_support_search_finds_the_smallest_working_factor_up_to_1000x(support):
    """Galloping search, then bisection (issue 15, item 4): the factor works at every point, one
    step of 1.05 less does not, and 0.01 (a factor near 100, beyond the old 17.8x limit) is found."""
    from meshverify.rk.shape import COND_LIMIT, _evaluate, find_pairs, smallest_working_support

    ns = make_nodes(QuadDomain.box(0, 1, 0, 1), "grid", 0.25)
    pts, h = ns.points, 0.25
    a = np.full(len(pts), support * h)
    factor = smallest_working_support(pts, pts, a, 1, "cubic_bspline", float(np.median(a)))
    assert factor is not None and 1.0 < factor <= 1000.0

    def regular(f):
        _, _, cond = _evaluate(pts, pts, a * f, find_pairs(pts, pts, a * f), 1, "cubic_bspline", False,
                               float(np.median(a)))
        return bool(np.all(cond <= COND_LIMIT))

    assert regular(factor) and (factor / 1.05 <= 1.0 + 1e-12 or not regular(factor / 1.05))
    if support == 0.01:
        assert factor > 17.8


def test_the_support_search_gives_up_where_no_support_can_help():
    """Two nodes cannot carry a linear basis in 2D whatever the support: no factor, and no search
    beyond the supports that already cover the node set."""
    from meshverify.rk.shape import smallest_working_support

    nodes = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert smallest_working_support(nodes, nodes, np.full(2, 0.1), 1, "cubic_bspline", 0.1) is None
