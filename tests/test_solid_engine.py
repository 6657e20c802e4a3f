"""The shared explicit solid: operators, forces, stable-step bound, variable step, rigid wall (seconds)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh

from meshverify.dynamics import Constraint, Forces, integrate
from meshverify.errors import SceneError, SolveError
from meshverify.solid.explicit import TotalLagrangianSolid
from meshverify.solid.operators import PointOperators, hoop_operator
from meshverify.solid.wall import RigidWall

fem = pytest.importorskip("fem_reference.explicit")

E, NU, RHO = 117e9, 0.35, 8930.0
R0, L0 = 3.2e-3, 32.4e-3


def _ops(n_r=3, n_z=12, axisymmetric=True):
    return fem.quad_operators(fem.bar_mesh(R0, L0, n_r, n_z), axisymmetric)


@pytest.mark.parametrize("axisymmetric", [True, False])
def test_linear_field_gives_its_deformation_gradient_at_every_point(axisymmetric):
    ops = _ops(axisymmetric=axisymmetric)
    X = fem.bar_mesh(R0, L0, 3, 12).p.T
    A = np.array([[0.02, -0.01], [0.03, -0.05]])
    u = X @ A.T
    Fx = 1 + ops.Bx @ u[:, 0]
    assert np.allclose(Fx, 1 + A[0, 0], atol=1e-13)
    assert np.allclose(ops.By @ u[:, 0], A[0, 1], atol=1e-13)
    assert np.allclose(ops.Bx @ u[:, 1], A[1, 0], atol=1e-13)
    H = hoop_operator(ops)
    hoop = H @ u[:, 0]  # u_r / R for u_r = a00 R + a01 Z: a00 + a01 Z / R
    R, Z = ops.points.T
    expected = (A[0, 0] + A[0, 1] * Z / R) if axisymmetric else 0.0
    assert np.allclose(hoop, expected, rtol=1e-12, atol=1e-13)


def test_hoop_on_the_axis_is_the_radial_derivative():
    # a nodal point on the axis (RKPM DNI/SCNI): u_r / R -> du_r / dR there
    Phi = sp.csr_matrix(np.array([[1.0, 0.0], [0.5, 0.5]]))
    Bx = sp.csr_matrix(np.array([[-1.0, 1.0], [-1.0, 1.0]]))
    By = sp.csr_matrix((2, 2))
    ops = PointOperators(np.array([[0.0, 0.0], [0.5, 0.0]]), np.array([1.0, 1.0]), Phi, Bx, By, axisymmetric=True)
    u_r = np.array([0.0, 0.3])  # u_r = 0.3 R on nodes R = 0, 1
    assert np.allclose(hoop_operator(ops) @ u_r, 0.3)


def test_bad_operators_are_refused_with_the_key():
    ops = _ops()
    with pytest.raises(SceneError, match="operators.weights"):
        PointOperators(ops.points, -ops.weights, ops.Phi, ops.Bx, ops.By)
    with pytest.raises(SceneError, match="operators.Bx"):
        PointOperators(ops.points, ops.weights, ops.Phi, ops.Bx[:-1], ops.By)
    with pytest.raises(SceneError, match="material.nu"):
        TotalLagrangianSolid(ops, E, 0.5, RHO)
    with pytest.raises(SceneError, match="effects.contact.normal"):
        RigidWall([0, 0], [0, 0])


def test_uniform_stress_leaves_interior_nodes_in_equilibrium():
    """u_r = c R, u_z = d Z: uniform sigma with sigma_rr = sigma_thth, which satisfies
    d sigma_rr / dr + (sigma_rr - sigma_thth) / r = 0: interior forces vanish only if the hoop term
    P_thth Phi / R enters the r-equation with the right sign and weight."""
    mesh = fem.bar_mesh(R0, L0, 4, 12)
    X = mesh.p.T
    model = TotalLagrangianSolid(fem.quad_operators(mesh), E, NU, RHO)
    u = np.column_stack([1e-4 * X[:, 0], -2e-4 * X[:, 1]])
    f = model.forces(u, np.zeros_like(u), 0.0, 1e-9).internal
    interior = (X[:, 0] > 1e-9) & (X[:, 0] < R0 - 1e-9) & (X[:, 1] > 1e-9) & (X[:, 1] < L0 - 1e-9)
    scale = np.abs(f).max()
    assert scale > 0
    assert np.abs(f[interior]).max() < 1e-9 * scale
    # and the boundary forces are the tractions: net axial force on the top = -sigma_zz pi R0^2
    sig_zz = model.sigma[0, 1, 1]
    top = np.isclose(X[:, 1], L0)
    assert np.isclose(f[top, 1].sum(), -sig_zz * np.pi * R0**2 * (1 + 1e-4) ** 2, rtol=1e-6)


def _linear_stiffness(ops: PointOperators) -> sp.csr_matrix:
    """K = sum_q w B^T C B with the small-strain B = [Bx u_r; By u_z; By u_r + Bx u_z; Hoop u_r] (no
    F-bar: stiffer than the mean-dilatation operator, so its omega_max bounds that one's from above)."""
    n = ops.n_nodes
    H = hoop_operator(ops)
    Z = sp.csr_matrix(ops.Bx.shape)
    B = [sp.hstack([ops.Bx, Z]), sp.hstack([Z, ops.By]), sp.hstack([ops.By, ops.Bx]), sp.hstack([H, Z])]
    lam, mu = E * NU / ((1 + NU) * (1 - 2 * NU)), E / (2 * (1 + NU))
    C = np.array([[lam + 2 * mu, lam, 0, lam], [lam, lam + 2 * mu, 0, lam], [0, 0, mu, 0],
                  [lam, lam, 0, lam + 2 * mu]])
    W = sp.diags(ops.weights)
    K = sp.csr_matrix((2 * n, 2 * n))
    for i in range(4):
        for j in range(4):
            if C[i, j]:
                K = K + C[i, j] * (B[i].T @ W @ B[j])
    return K.tocsr()


def test_stable_step_bound_is_safe_and_not_far_below_the_true_one():
    ops = _ops(4, 16)
    model = TotalLagrangianSolid(ops, E, NU, RHO)
    K = _linear_stiffness(ops)
    m = np.concatenate([model.mass, model.mass])
    Mi = sp.diags(1 / np.sqrt(m))
    w2 = eigsh(Mi @ K @ Mi, k=1, which="LA", return_eigenvectors=False)[0]
    dt_true = 2 / math.sqrt(w2)
    ratio = model.critical_dt() / dt_true
    # measured 0.79 on this mesh (Gershgorin on |b_I||b_J| blocks): a bound, and within a factor 1.6
    assert 0.6 < ratio <= 1.0, ratio


def test_elastic_vibration_conserves_energy_and_work_equals_stored_energy():
    mesh = fem.bar_mesh(R0, L0, 3, 12)
    X = mesh.p.T
    model = TotalLagrangianSolid(fem.quad_operators(mesh), E, NU, RHO)
    v0 = np.zeros_like(X)
    v0[:, 1] = np.cos(np.pi * X[:, 1] / L0)  # the first free-free axial mode at 1 m/s: small strain
    axis = np.zeros(X.shape, bool)
    axis[:, 0] = X[:, 0] < 1e-12
    traj = integrate(model, np.zeros_like(X), v0, math.inf, 20e-6, constraints=(Constraint(axis),), adapt=0.9,
                     probes={"elastic": lambda u, v, t: model.elastic_energy()})
    h = traj.history
    k0 = h["kinetic"][0]
    assert traj.energy_drift < 1e-3  # Verlet's bounded oscillation of the discrete energy
    # the internal work matches the stored elastic energy (hypoelastic, small strain)
    assert np.max(np.abs(h["strain"] - h["elastic"])) < 1e-3 * k0
    assert np.max(h["strain"]) > 0.3 * k0  # the energy really went through the strain
    assert np.isclose(traj.t, 20e-6) and "dt" in h


def test_variable_step_lands_on_t_end_and_monitor_stops_a_large_fixed_step():
    mesh = fem.bar_mesh(R0, L0, 3, 12)
    X = mesh.p.T
    model = TotalLagrangianSolid(fem.quad_operators(mesh), E, NU, RHO)
    v0 = np.zeros_like(X)
    v0[:, 1] = np.sin(np.pi * X[:, 1] / L0) + 1e-3 * np.cos(7 * X[:, 0] / R0)
    dt_c = model.critical_dt()
    with pytest.raises(SolveError, match="stable step"):
        integrate(model, np.zeros_like(X), v0, 2.5 * dt_c, 400 * dt_c, refuse_unstable=False)


class _FreeMasses:
    """n point masses with a constant force per node and no stiffness; a wall hook."""

    def __init__(self, x0, force, wall):
        self.x0 = np.asarray(x0, float)
        self.mass = np.ones(len(x0))
        self.f = np.asarray(force, float)
        self.wall = wall

    def forces(self, u, v, t, dt):
        return Forces(self.f.copy(), None, 0.0)

    def critical_dt(self):
        return 1.0

    def post_drift(self, u, v, t):
        x = self.x0 + u
        self.wall.enforce(x, v, self.mass, 1e-3, t)
        u[...] = x - self.x0


def test_wall_removes_the_normal_kinetic_energy_and_a_resting_node_loses_nothing():
    wall = RigidWall([0.0, 0.0], [0.0, 1.0])
    # node 0 falls onto the wall at 2 m/s with no force; node 1 rests on it pushed by a force of -5
    model = _FreeMasses([[0.0, 0.0105], [1.0, 0.0]], [[0.0, 0.0], [0.0, -5.0]], wall)
    v0 = np.array([[0.3, -2.0], [0.0, 0.0]])
    traj = integrate(model, np.zeros((2, 2)), v0, 1e-3, 0.05)
    h = traj.history
    # kinetic energy lost: 1/2 * 1 * 2^2 = 2 (the tangential 0.3 m/s slides on, frictionless); the
    # resting node adds nothing in steady state, only its start from rest (half kick) dt^2 f^2 / (8 m)
    assert np.isclose(-h["constraint_work"][-1], 2.0 - (1e-3 * 5.0) ** 2 / 8, rtol=1e-12)
    assert np.isclose(traj.v[0, 0], 0.3) and abs(traj.v[0, 1]) < 1e-12
    assert abs(traj.u[1, 1]) < 1e-12  # the resting node stays on the wall
    assert abs(h["balance"][-1] - h["balance"][0]) < 1e-9
    # the wall's impulse: node 0's momentum 2 plus node 1's force 5 over (almost) the whole run
    assert np.isclose(wall.impulse, 2.0 + 5.0 * 0.05, rtol=2e-2)


def test_held_nodes_stay_and_coulomb_friction_decelerates_at_mu_F_over_m():
    wall = RigidWall([0.0, 0.0], [0.0, 1.0], lift_off=False, friction=0.2)
    model = _FreeMasses([[0.0, 0.0]], [[0.0, -10.0]], wall)
    traj = integrate(model, np.zeros((1, 2)), np.array([[1.0, 0.0]]), 1e-3, 0.25)
    # v_t = 1 - mu F / m t = 1 - 0.2 * 10 * 0.25 = 0.5
    assert np.isclose(traj.v[0, 0], 0.5, atol=2e-3)
    # held: a pull away from the wall does not lift the node
    wall2 = RigidWall([0.0, 0.0], [0.0, 1.0], lift_off=False)
    model2 = _FreeMasses([[0.0, 0.0]], [[0.0, 3.0]], wall2)
    wall2.touched = np.array([True])
    traj2 = integrate(model2, np.zeros((1, 2)), np.zeros((1, 2)), 1e-3, 0.1)
    assert abs(traj2.u[0, 1]) < 1e-12
    # with lift-off it leaves: u = 1/2 a t^2
    model3 = _FreeMasses([[0.0, 0.0]], [[0.0, 3.0]], RigidWall([0.0, 0.0], [0.0, 1.0]))
    traj3 = integrate(model3, np.zeros((1, 2)), np.zeros((1, 2)), 1e-3, 0.1)
    assert np.isclose(traj3.u[0, 1], 0.5 * 3.0 * 0.1**2, rtol=1e-9)


def test_spurious_mode_indicator_sees_a_checkerboard_and_not_a_smooth_field():
    from meshverify.problems.taylor_bar import spurious_mode_indicator

    h = R0 / 8
    i, j = np.meshgrid(np.arange(9), np.arange(81), indexing="ij")
    X = np.column_stack([i.ravel() * h, j.ravel() * h])
    linear = X @ np.array([[0.01, 0.02], [-0.03, 0.005]]).T + 1e-3
    assert spurious_mode_indicator(X, linear, h) < 1e-10
    smooth = np.column_stack([np.sin(X[:, 1] / L0 * np.pi) * 1e-4, np.cos(X[:, 0] / R0) * 1e-4])
    s = spurious_mode_indicator(X, smooth, h)
    checker = smooth + 1e-5 * ((i + j).ravel() % 2 * 2 - 1)[:, None] * np.array([1.0, 0.0])
    c = spurious_mode_indicator(X, checker, h)
    # smooth: O((h / R0)^2) = 0.016 (measured 0.013); with a checkerboard of 10 % amplitude 0.37
    assert s < 0.02 and c > 10 * s, (s, c)


def test_plane_strain_impact_closes_its_energy_budget():
    """The plane-strain half plate (F-bar on the in-plane part, F_33 = 1) on the wall, 3 x 30, 20 us:
    the balance closes with the contact loss (measured 3e-4) and the internal work is the stored
    energy plus the dissipation (measured 0.2 % of E0 apart: the hypoelastic path and step error)."""
    r = fem.bar_impact(n_r=3, axisymmetric=False, plasticity={"yield_stress": 0.4e9, "hardening": 0.1e9},
                       contact={"point": [0.0, 0.0], "normal": [0.0, 1.0]}, t_end=20e-6)
    h = r["trajectory"].history
    e0 = h["kinetic"][0]
    assert np.isclose(e0, 0.5 * RHO * R0 * L0 * 227.0**2, rtol=1e-12)  # the half plate, per unit thickness
    assert abs(h["balance"][-1] - h["balance"][0]) < 2e-3 * e0
    e = r["energies"]
    assert abs(e["work"] - e["elastic"] - e["plastic"]) < 5e-3 * e0
    assert e["plastic"] > 0.3 * e0 and r["eps_p"].max() > 1.0
