"""The shared norms integrate known fields exactly; node sets and geometry are consistent."""

from __future__ import annotations

import numpy as np
import pytest

from meshverify.geometry import PolygonDomain, QuadDomain, QuarterPlateWithHole
from meshverify.nodes import make_nodes
from meshverify.norms import error_norms, l2_norm
from meshverify.problems import make_problem
from meshverify.solution import Solution


class FieldSolution(Solution):
    """A 'discrete solution' given by formulas, to test the norms against hand-computed values."""

    method = "formula"

    def __init__(self, u, grad, ncomp):
        self._u, self._g, self.n_components = u, grad, ncomp

    @property
    def nodes(self):
        return np.zeros((1, 2))

    @property
    def values(self):
        return np.zeros((1, self.n_components))

    def evaluate(self, x):
        return self._u(x)

    def gradient(self, x):
        return self._g(x)


def test_norms_of_a_polynomial_error_are_exact():
    # poisson_sine's exact u minus u_h = x^2 y is a polynomial error e = -x^2 y (the sine part cancels).
    p = make_problem("poisson_sine")
    uh = FieldSolution(
        lambda x: p.exact_u(x) + (x[:, 0] ** 2 * x[:, 1])[:, None],
        lambda x: p.exact_grad(x) + np.stack([2 * x[:, 0] * x[:, 1], x[:, 0] ** 2], axis=1)[:, None, :],
        1,
    )
    err = error_norms(p, uh, h=0.1)
    # ||x^2 y||^2 = 1/5 * 1/3; ||u||^2 = 1/4; |grad|^2 = int 4x^2y^2 + x^4 = 4/9 + 1/5; |u|_H1^2 = pi^2/2
    assert err["l2"] == pytest.approx(np.sqrt((1 / 15) / 0.25), rel=1e-12)
    assert err["h1"] == pytest.approx(np.sqrt((4 / 9 + 1 / 5) / (np.pi**2 / 2)), rel=1e-10)
    assert err["energy"] == pytest.approx(err["h1"], rel=1e-14)
    # max |e| = 1 at the corner (1, 1); it is sampled at the quadrature points, the closest of
    # which lies 0.0047 from each edge at h = 0.1
    assert err["max_abs"] == pytest.approx(1.0, abs=2e-2)


def test_elastic_energy_norm_of_a_linear_error():
    p = make_problem("timoshenko_beam")
    eps = 1e-4  # e = (eps * x, 0): eps_xx = eps, energy density (lam + 2 mu) eps^2 in plane stress
    uh = FieldSolution(
        lambda x: p.exact_u(x) - np.column_stack([eps * x[:, 0], 0 * x[:, 0]]),
        lambda x: p.exact_grad(x) - np.array([[eps, 0.0], [0.0, 0.0]])[None],
        2,
    )
    x, w = p.domain.quadrature(4.0)
    ua = np.dot(w, p.material.energy_density(p.exact_grad(x)))
    expected = np.sqrt((p.material.lam + 2 * p.material.mu) * eps**2 * 48 * 12 / ua)
    assert error_norms(p, uh, h=4.0)["energy"] == pytest.approx(expected, rel=1e-10)


@pytest.mark.parametrize(
    "domain,area",
    [
        (QuadDomain([(0, 0), (48, 44), (48, 60), (0, 44)]), 48 * (44 + 16) / 2),
        (QuarterPlateWithHole(1.0, 5.0), 25 - np.pi / 4),
        (PolygonDomain([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]), 3.0),
    ],
)
def test_domain_quadrature_is_exact_for_area_and_moments(domain, area):
    x, w = domain.quadrature(0.5)
    assert w.sum() == pytest.approx(area, rel=1e-12)
    assert np.all(domain.contains(x, tol=1e-9))


def test_hole_plate_quadrature_integrates_r_squared_exactly():
    # int over [0,5]^2 minus quarter disc of (x^2 + y^2) = 2 * 5^4/3 - pi/8
    x, w = QuarterPlateWithHole(1.0, 5.0).quadrature(0.5)
    assert np.dot(w, (x**2).sum(axis=1)) == pytest.approx(2 * 625 / 3 - np.pi / 8, rel=1e-12)


def test_l2_norm_shapes():
    w = np.full(4, 0.25)
    assert l2_norm(np.ones((4, 2, 2)), w) == pytest.approx(2.0)


@pytest.mark.parametrize("kind", ["grid", "perturbed", "random"])
def test_node_sets_tag_boundaries_and_tile_the_domain(kind):
    dom = QuadDomain.box(0.0, 2.0, 0.0, 1.0)
    ns = make_nodes(dom, kind, 0.1, jitter=0.3, seed=3)
    assert len(ns) == 21 * 11
    assert set(ns.boundary) == {"bottom", "right", "top", "left"}
    assert len(ns.boundary["left"]) == 11 and len(ns.boundary["bottom"]) == 21
    assert np.all(dom.contains(ns.points))
    assert ns.volumes.sum() == pytest.approx(2.0, rel=1e-12)
    assert np.all(ns.volumes > 0)
    if kind != "grid":  # seeded: the same seed gives the same nodes, another seed others
        again = make_nodes(dom, kind, 0.1, jitter=0.3, seed=3)
        other = make_nodes(dom, kind, 0.1, jitter=0.3, seed=4)
        assert np.array_equal(again.points, ns.points) and not np.array_equal(other.points, ns.points)


def test_perturbed_jitter_is_bounded_and_keeps_boundary_nodes():
    dom = QuadDomain.box(0.0, 1.0, 0.0, 1.0)
    grid = make_nodes(dom, "grid", 0.1)
    pert = make_nodes(dom, "perturbed", 0.1, jitter=0.3, seed=1)
    shift = np.abs(pert.points - grid.points)
    assert shift.max() <= 0.03 + 1e-15 and shift.max() > 0.02
    assert np.array_equal(pert.points[grid.on_boundary], grid.points[grid.on_boundary])


def test_particle_values_off_the_hull_are_a_linear_fit_not_the_nearest_particle():
    from meshverify.solution import ParticleSolution

    # cell-centred particles of the unit square at dx = 0.1: the edge x = 1 lies dx/2 beyond the last column
    x = np.stack(np.meshgrid(np.arange(10) + 0.5, np.arange(10) + 0.5), -1).reshape(-1, 2) * 0.1
    u = np.column_stack([1 + 2 * x[:, 0] - x[:, 1], 3 * x[:, 1]])
    points = np.array([[1.0, 0.5], [1.0, 1.0], [0.0, 0.0]])
    exact = np.column_stack([1 + 2 * points[:, 0] - points[:, 1], 3 * points[:, 1]])
    sol = ParticleSolution("pd", x, u)
    assert np.abs(sol.evaluate(points) - exact).max() < 1e-12  # the nearest particle would be 0.1 off
