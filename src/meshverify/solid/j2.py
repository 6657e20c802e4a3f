"""J2 plasticity with linear isotropic hardening at finite deformation: a hypoelastic Jaumann-type
update with Hughes-Winget incremental objectivity and radial return, one compiled point kernel
shared by every explicit method (FEM reference, explicit RKPM, total-Lagrangian SPH).

Step t_n -> t_n+1 at each of q material points, given the deformation gradients F_n and F_n+1
(Hughes & Winget 1980; Simo & Hughes 1998, sec. 8.3 and Box 3.2):

    F_mid = (F_n + F_n+1) / 2,          dL = (F_n+1 - F_n) F_mid^-1     (velocity gradient x dt)
    dD = sym(dL),  dW = skew(dL),       Q = (I - dW/2)^-1 (I + dW/2)   (Cayley transform, orthogonal)
    sigma* = Q sigma_n Q^T                                               (rotate the old stress)
    sigma_tr = sigma* + lambda tr(dD) I + 2 mu dD                         (elastic trial)
    s_tr = dev(sigma_tr),  q_tr = sqrt(3/2 s_tr : s_tr),
    f = q_tr - (sigma_y0 + H eps_p_n)
    f <= 0: sigma_n+1 = sigma_tr
    f > 0:  delta = f / (3 mu + H),  s_n+1 = s_tr (1 - 3 mu delta / q_tr),  eps_p_n+1 = eps_p_n + delta
            (radial return; then q_n+1 = sigma_y0 + H eps_p_n+1 exactly)

with lambda = E nu / ((1 + nu)(1 - 2 nu)), mu = E / (2 (1 + nu)). The rate this integrates is the
Jaumann rate of Cauchy stress, sigma' = dsigma/dt - W sigma + sigma W = C : D (Belytschko, Liu &
Moran 2000, sec. 5.4.4 and Box 5.8); a hypoelastic law, so elastic energy is stored only up to the
usual O(strain^2 x rotation) path dependence of hypoelasticity.

Why Hughes-Winget: for a rigid rotation increment F_n+1 = R F_n the midpoint rule gives dD = 0
exactly and dW = 2 tan(theta/2) [n]x, whose Cayley transform Q is the rotation R itself for any
step size; the stress is rotated, not changed, and no plastic strain appears (no spurious stress
under rotation, incremental objectivity). A forward-Euler spin update I + dW would grow the stress
norm by a factor (1 + theta^2)^(1/2) per step.

Plastic dissipation per unit REFERENCE volume in the step is the exact work of the return for linear
hardening, J_n+1 (sigma_y0 + H eps_p_n + H delta / 2) delta: the integral of sigma_y(eps_p) over
[eps_p_n, eps_p_n+1], so its sum telescopes to sigma_y0 eps_p + H eps_p^2 / 2 (per unit current
volume) whatever the step size.

Components (0, 1, 2) are (x, y, z out of plane) in plane strain (F[2, 2] = 1, zero out-of-plane
shear) or (r, z, theta) in axisymmetry (F[2, 2] = 1 + u_r / R, the hoop stretch). Units are whatever
E, yield_stress and hardening are given in (stresses all in the same unit, e.g. Pa); strains and
stretches are dimensionless.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..material import von_mises  # noqa: F401 - the one von Mises, re-exported for the explicit engines

__all__ = ["J2_BLOCK", "elastic_energy", "elastic_energy_density", "j2_point", "j2_update", "von_mises"]

J2_BLOCK = 64  # points per parallel work item


@njit(cache=True, inline="always", error_model="numpy")
def _inv3(A, out):
    """out = A^-1 for a 3x3 array (cofactors); returns det(A)."""
    c00 = A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]
    c01 = A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2]
    c02 = A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]
    det = A[0, 0] * c00 + A[0, 1] * c01 + A[0, 2] * c02
    r = 1.0 / det
    out[0, 0] = c00 * r
    out[1, 0] = c01 * r
    out[2, 0] = c02 * r
    out[0, 1] = (A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2]) * r
    out[1, 1] = (A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0]) * r
    out[2, 1] = (A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1]) * r
    out[0, 2] = (A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1]) * r
    out[1, 2] = (A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2]) * r
    out[2, 2] = (A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]) * r
    return det


@njit(cache=True, error_model="numpy")
def j2_point(p, F_old, F_new, sigma, eps_p, lam, mu, yield_stress, H, P_out, dissipation_out, scratch):
    """The update of point p alone (the body of ``j2_update``), for use inside other compiled loops.

    lam, mu: Lame constants; scratch: (9, 3, 3) float64 work array (one per thread or block).
    Same arrays, formulas and conventions as ``j2_update``.
    """
    Fm, Fmi, dL, A, Ai, Q, T, S, Fi = (
        scratch[0],
        scratch[1],
        scratch[2],
        scratch[3],
        scratch[4],
        scratch[5],
        scratch[6],
        scratch[7],
        scratch[8],
    )
    for i in range(3):
        for j in range(3):
            Fm[i, j] = 0.5 * (F_old[p, i, j] + F_new[p, i, j])
    _inv3(Fm, Fmi)
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += (F_new[p, i, k] - F_old[p, i, k]) * Fmi[k, j]
            dL[i, j] = acc
    # half spin W/2 and the Cayley rotation Q = (I - W/2)^-1 (I + W/2)
    for i in range(3):
        for j in range(3):
            w = 0.25 * (dL[i, j] - dL[j, i])
            d = 1.0 if i == j else 0.0
            A[i, j] = d - w
            S[i, j] = d + w
    _inv3(A, Ai)
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += Ai[i, k] * S[k, j]
            Q[i, j] = acc
    # sigma* = Q sigma Q^T
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += Q[i, k] * sigma[p, k, j]
            T[i, j] = acc
    trD = dL[0, 0] + dL[1, 1] + dL[2, 2]
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += T[i, k] * Q[j, k]
            S[i, j] = acc + 2.0 * mu * 0.5 * (dL[i, j] + dL[j, i])
        S[i, i] += lam * trD
    # radial return on the deviator
    pm = (S[0, 0] + S[1, 1] + S[2, 2]) / 3.0
    ss = 0.0
    for i in range(3):
        for j in range(3):
            dev = S[i, j] - (pm if i == j else 0.0)
            ss += dev * dev
    q_tr = np.sqrt(1.5 * ss)
    sy = yield_stress + H * eps_p[p]
    f = q_tr - sy
    diss = 0.0
    if f > 0.0:
        delta = f / (3.0 * mu + H)
        scale = 1.0 - 3.0 * mu * delta / q_tr
        for i in range(3):
            for j in range(3):
                if i == j:
                    S[i, j] = pm + (S[i, j] - pm) * scale
                else:
                    S[i, j] = S[i, j] * scale
        eps_p[p] += delta
        diss = (sy + 0.5 * H * delta) * delta
    for i in range(3):
        for j in range(3):
            sigma[p, i, j] = S[i, j]
    # P = J sigma F^-T
    J = _inv3(F_new[p], Fi)
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += S[i, k] * Fi[j, k]
            P_out[p, i, j] = J * acc
    dissipation_out[p] = J * diss


@njit(parallel=True, cache=True, error_model="numpy")
def j2_update(F_old, F_new, sigma, eps_p, E, nu, yield_stress, hardening, P_out, dissipation_out):
    """Hughes-Winget objective update of Cauchy stress with J2 radial return (linear isotropic
    hardening sigma_y = yield_stress + hardening * eps_p), then P = J sigma F^-T.

    F_old, F_new: (q, 3, 3) deformation gradients at t_n and t_n+1 (read only).
    sigma: (q, 3, 3) Cauchy stress at t_n, overwritten with the stress at t_n+1.
    eps_p: (q,) equivalent plastic strain, updated in place.
    E, nu, yield_stress, hardening: floats; yield_stress = np.inf gives a purely hypoelastic update.
    P_out: (q, 3, 3) first Piola-Kirchhoff stress at t_n+1, J sigma F_new^-T.
    dissipation_out: (q,) plastic work of the step per unit reference volume,
    J_n+1 (sigma_y_n + H delta / 2) delta (exact for linear hardening); 0 for an elastic step.
    Formulas in the module docstring (Hughes & Winget 1980; Simo & Hughes 1998, Box 3.2).
    """
    q = F_new.shape[0]
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    mu = E / (2.0 * (1.0 + nu))
    H = hardening
    nblk = (q + J2_BLOCK - 1) // J2_BLOCK
    if nblk == 1:  # a few points: no parallel region (its launch costs more than the work)
        scratch = np.empty((9, 3, 3))
        for p in range(q):
            j2_point(p, F_old, F_new, sigma, eps_p, lam, mu, yield_stress, H, P_out, dissipation_out, scratch)
        return
    for b in prange(nblk):
        scratch = np.empty((9, 3, 3))  # per block of points, not per point
        for p in range(b * J2_BLOCK, min(q, (b + 1) * J2_BLOCK)):
            j2_point(p, F_old, F_new, sigma, eps_p, lam, mu, yield_stress, H, P_out, dissipation_out, scratch)


@njit(cache=True, error_model="numpy")
def elastic_energy(sigma, F, weights, E, nu):
    """Total stored elastic energy sum_q w_q J_q ((1 + nu) sigma_q : sigma_q - nu tr(sigma_q)^2) / (2 E),
    the compiled sum of ``elastic_energy_density`` times reference weights w (q,) (volumes); a float.
    sigma, F: (q, 3, 3). A serial sum in point order: a parallel reduction would make the recorded
    energy depend on the number of threads (at round-off), which follows the machine's load."""
    total = 0.0
    for p in range(F.shape[0]):
        J = (
            F[p, 0, 0] * (F[p, 1, 1] * F[p, 2, 2] - F[p, 1, 2] * F[p, 2, 1])
            - F[p, 0, 1] * (F[p, 1, 0] * F[p, 2, 2] - F[p, 1, 2] * F[p, 2, 0])
            + F[p, 0, 2] * (F[p, 1, 0] * F[p, 2, 1] - F[p, 1, 1] * F[p, 2, 0])
        )
        ss = 0.0
        for i in range(3):
            for j in range(3):
                ss += sigma[p, i, j] * sigma[p, i, j]
        tr = sigma[p, 0, 0] + sigma[p, 1, 1] + sigma[p, 2, 2]
        total += weights[p] * J * ((1.0 + nu) * ss - nu * tr * tr) / (2.0 * E)
    return total


def elastic_energy_density(sigma: np.ndarray, F: np.ndarray, E: float, nu: float) -> np.ndarray:
    """Stored elastic energy per unit reference volume, J (1/2) sigma : C^-1 : sigma, shape (q,).

    C^-1 : sigma = ((1 + nu) sigma - nu tr(sigma) I) / E, so the density is
    J ((1 + nu) sigma : sigma - nu tr(sigma)^2) / (2 E). This is the hypoelastic convention (the
    complementary energy of the current Cauchy stress, as LS-DYNA and most explicit codes report it),
    exact in small strain. sigma: (q, 3, 3) Cauchy stress, F: (q, 3, 3), J = det F.
    """
    sigma = np.asarray(sigma, dtype=float)
    J = np.linalg.det(np.asarray(F, dtype=float))
    tr = np.trace(sigma, axis1=1, axis2=2)
    ss = np.einsum("qij,qij->q", sigma, sigma)
    return J * ((1.0 + nu) * ss - nu * tr**2) / (2.0 * E)
