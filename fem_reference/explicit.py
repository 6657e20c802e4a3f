"""Explicit FEM reference for impact: the Taylor bar (and its elastic contact checks) with scikit-fem
Q4 elements through the shared total-Lagrangian solid engine.

Mesh: ``MeshQuad.init_tensor`` of the bar (R, Z) in [0, R0] x [0, L0] with n_r x n_z bilinear
quadrilaterals (``ElementQuad1``), 2 x 2 Gauss points (``intorder = 3``). At each Gauss point q of
element e the operators of ``meshverify.solid.operators.PointOperators`` are read from the skfem
basis: Phi_qI = N_I(X_q), Bx_qI = dN_I/dR, By_qI = dN_I/dZ (reference configuration), weights
w_q = |det J| w_gauss (x 2 pi R_q in axisymmetry, x 1 per unit thickness in plane strain); groups
= element index, so each element gets the mean-dilatation F-bar (Nagtegaal, Parks & Rice 1974):
the Q4 that does not lock under isochoric plastic flow. Lumped mass: the row sum rho Phi^T w
(for Q4 this is the standard "area-weighted" lumped mass in axisymmetry).

Boundary conditions: u_r = 0 on the axis R = 0 (symmetry; plane strain: u_x = 0 on x = 0, the half
of a plate of width 2 R0); optional lateral confinement u_r = 0 on R = R0 (the 1D-strain contact
check). Contact: the rigid wall of ``meshverify.solid.wall`` (kinematic, frictionless by default).
Time integration: ``meshverify.dynamics.integrate`` with the variable step dt_k = cfl *
critical_dt() (the engine's Gershgorin bound, following the flattening face) unless a fixed dt is
given. Independent reference for the figures: issue 14 (an axisymmetric mean-dilatation Q4 code,
Jaumann rate, kinematic frictionless wall).

Measured with this code (Taylor bar, cfl 0.9, ``bar_impact(n_r=5 | 10 | 20, plasticity={"yield_stress":
0.4e9, "hardening": 0.1e9}, contact={"point": [0, 0], "normal": [0, 1]})``), against the independent
5 x 50 / 10 x 100 / 20 x 200 figures:

    L_f (mm)          21.476 / 21.467 / 21.463      (21.470 / 21.466 / 21.462)
    R_f (mm)          7.2226 / 7.3165 / 7.3510      (7.226 / 7.318 / 7.353)
    block eps_p       3.249 / 3.390 / 3.429         (3.25 / 3.38 / 3.43)
    max eps_p         3.53 / 4.11 / 4.81            (3.39 / 4.14 / 4.79)
    largest face gap  0.253 / 0.269 / 0.274 mm at 3.4 / 3.2 / 2.8 us   (0.27 mm at 3 us)
    steps             10505 / 26103 / 54256
    lift_off = false: L_f 21.437 / 21.421 mm, R_f 7.118 / 7.179 mm, max eps_p 3.08 / 3.28 (5 x 50 / 10 x 100)

Energy at 80 us, 20 x 200: plastic 99.47 %, elastic 0.172 %, kinetic 0.037 %, contact loss 0.333 % of
239.81 J; balance closes to 6e-6. Halving the step (cfl 0.45) at 5 x 50 moves L_f by 0.0015 mm and
R_f by 0.0001 mm.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import scipy.sparse as sp
from skfem import Basis, ElementQuad1, MeshQuad

from meshverify.dynamics import Constraint, integrate
from meshverify.errors import SceneError
from meshverify.solid.explicit import TotalLagrangianSolid
from meshverify.solid.operators import PointOperators
from meshverify.solid.wall import RigidWall

__all__ = ["bar_mesh", "quad_operators", "bar_impact"]


def bar_mesh(R0: float, L0: float, n_r: int, n_z: int) -> MeshQuad:
    """Structured Q4 mesh of [0, R0] x [0, L0] with n_r x n_z elements."""
    if not (isinstance(n_r, int | np.integer) and n_r >= 1):
        raise SceneError("n_r", n_r, "an integer >= 1")
    if not (isinstance(n_z, int | np.integer) and n_z >= 1):
        raise SceneError("n_z", n_z, "an integer >= 1")
    return MeshQuad.init_tensor(np.linspace(0.0, R0, n_r + 1), np.linspace(0.0, L0, n_z + 1))


def quad_operators(mesh: MeshQuad, axisymmetric: bool = True) -> PointOperators:
    """PointOperators of Q4 on ``mesh`` at 2 x 2 Gauss points: Phi, Bx, By (q, n) from skfem's basis,
    q = 4 n_elements, weights |det J| w_gauss (2 pi R in axisymmetry), groups = element index."""
    basis = Basis(mesh, ElementQuad1(), intorder=3)
    ne, nq = basis.dx.shape
    nb = basis.element_dofs.shape[0]
    rows = np.broadcast_to(np.arange(ne * nq).reshape(ne, nq)[None], (nb, ne, nq)).ravel()
    cols = np.broadcast_to(basis.element_dofs[:, :, None], (nb, ne, nq)).ravel()
    val = np.stack([basis.basis[i][0].value for i in range(nb)])  # (nb, ne, nq)
    grad = np.stack([basis.basis[i][0].grad for i in range(nb)])  # (nb, 2, ne, nq)
    n = basis.N
    shape = (ne * nq, n)

    def mat(data: np.ndarray) -> sp.csr_matrix:
        return sp.csr_matrix((data.ravel(), (rows, cols)), shape=shape)

    X = basis.global_coordinates().value  # (2, ne, nq)
    points = np.column_stack([X[0].ravel(), X[1].ravel()])
    w = basis.dx.ravel().copy()
    if axisymmetric:
        w *= 2.0 * np.pi * points[:, 0]
    groups = np.repeat(np.arange(ne), nq)
    return PointOperators(points=points, weights=w, Phi=mat(val), Bx=mat(grad[:, 0]), By=mat(grad[:, 1]),
                          axisymmetric=axisymmetric, groups=groups)


def bar_impact(R0: float = 3.2e-3, L0: float = 32.4e-3, v0: float = 227.0, n_r: int = 5, n_z: int | None = None,
               E: float = 117e9, nu: float = 0.35, rho: float = 8930.0, plasticity: dict | None = None,
               contact: dict | None = None, t_end: float = 80e-6, cfl: float = 0.9, dt: float | None = None,
               axisymmetric: bool = True, confined: bool = False, n_samples: int = 400,
               frames: int = 0, load=None) -> dict[str, Any]:
    """Explicit Q4 run of a bar (R, Z) in [0, R0] x [0, L0] moving at -v0 e_z onto the wall of
    ``contact`` (a validated effects.contact table; None: no wall, the bar flies on).

    n_z defaults to n_r round(L0 / R0) (5 x 50, 10 x 100, 20 x 200 for the Taylor bar).
    dt None: variable step cfl * critical_dt(); a number: that fixed step (the monitor checks it).
    load: None, or ``load(X, mass) -> f(u, v, t)`` the generic loads of the declared effects
    (``RunContext.explicit_load``) on the mesh nodes X (n, 2) with the lumped masses (n,).
    Returns: mesh nodes X (n, 2), u, v (n, 2), eps_p (q,) and nodal (n,), sigma (q, 3, 3), points,
    weights, trajectory (``meshverify.dynamics.Trajectory``), the model, timings (seconds for
    "plasticity", "contact", "integrate", "setup"), the wall (or None) and energies at t_end.
    """
    t0 = time.perf_counter()
    n_z = int(n_z) if n_z is not None else int(n_r) * max(1, round(L0 / R0))
    mesh = bar_mesh(R0, L0, int(n_r), n_z)
    ops = quad_operators(mesh, axisymmetric)
    X = mesh.p.T.copy()
    wall = RigidWall.from_params(contact) if contact is not None else None
    model = TotalLagrangianSolid(ops, E, nu, rho, plasticity=plasticity, wall=wall, reference=X)
    n = len(X)
    u0 = np.zeros((n, 2))
    v0_arr = np.zeros((n, 2))
    v0_arr[:, 1] = -v0
    mask = np.zeros((n, 2), bool)
    mask[:, 0] = X[:, 0] <= 1e-12 * R0  # the axis (plane strain: the symmetry line)
    if confined:
        mask[:, 0] |= X[:, 0] >= R0 * (1 - 1e-12)
    constraints = (Constraint(mask),)
    top = int(np.argmax(X[:, 1]))  # a node of the far end
    centre = int(np.flatnonzero((X[:, 0] <= 1e-12 * R0) & (X[:, 1] <= 1e-12 * L0))[0])
    probes = {
        "elastic_energy": lambda u, v, t: model.elastic_energy(),
        "plastic_dissipation": lambda u, v, t: model.plastic_dissipation,
        "length": lambda u, v, t: float(np.max(X[:, 1] + u[:, 1]) - np.min(X[:, 1] + u[:, 1])),
        "radius": lambda u, v, t: float(np.max(X[:, 0] + u[:, 0])),
        "top_vz": lambda u, v, t: float(v[top, 1]),
        "face_gap": lambda u, v, t: float(X[centre, 1] + u[centre, 1] - (wall.point[1] if wall else 0.0)),
        "impulse": lambda u, v, t: wall.impulse if wall is not None else 0.0,
    }
    external = load(X, model.mass) if load is not None else None
    setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    if dt is None:
        traj = integrate(model, u0, v0_arr, math.inf, t_end, constraints=constraints, probes=probes,
                         n_samples=n_samples, frames=frames, adapt=cfl, external=external)
    else:
        traj = integrate(model, u0, v0_arr, float(dt), t_end, constraints=constraints, probes=probes,
                         n_samples=n_samples, frames=frames, external=external)
    t_int = time.perf_counter() - t1
    h = traj.history
    energy0 = float(0.5 * np.sum(model.mass) * v0 * v0)
    eps_nodal = model.nodal_average(model.eps_p)
    return {
        "mesh": mesh, "X": X, "u": traj.u, "v": traj.v, "ops": ops, "model": model, "wall": wall,
        "trajectory": traj, "eps_p": model.eps_p.copy(), "eps_p_nodal": eps_nodal, "sigma": model.sigma.copy(),
        "points": ops.points, "weights": ops.weights, "n_r": int(n_r), "n_z": n_z,
        "timings": {"setup": setup, "integrate": t_int, **model.timings},
        "energy0": energy0,
        "energies": {"kinetic": float(h["kinetic"][-1]), "elastic": float(h["elastic_energy"][-1]),
                     "plastic": float(h["plastic_dissipation"][-1]), "work": float(h["strain"][-1]),
                     "contact_loss": -float(h["constraint_work"][-1]) if "constraint_work" in h else 0.0},
    }
