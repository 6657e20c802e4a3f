"""SPH for elastic solids: total- and updated-Lagrangian forces for the shared explicit integrator.

Total-Lagrangian (Bonet & Lok 1999; Ganzenmueller 2015), on the reference configuration X with
volumes V and corrected kernel gradients G_ij = A_i^-T grad W_ij (A_i = sum_j V_j (X_j - X_i)
(x) grad W_ij, so linear fields are differentiated exactly, boundary particles included):

    F_i = I + sum_j V_j (u_j - u_i) (x) G_ij,   E_i = (F_i^T F_i - I)/2,
    S_i = S0 + lam tr(E_i) I + 2 mu E_i  (St Venant-Kirchhoff),   P_i = F_i S_i,
    f_i = V_i sum_j V_j (P_i G_ij - P_j G_ji),   U = sum_i V_i (S0:E_i + lam/2 tr(E_i)^2 + mu E_i:E_i).

f = -dU/du exactly, so the semi-discrete system conserves energy (Verlet keeps it bounded).

With the ``plasticity`` effect (plane strain) the stress comes from the shared J2 update instead of
St Venant-Kirchhoff (``meshverify.solid.j2``: Hughes-Winget objective Jaumann-type update and radial
return, linear isotropic hardening): F_i from the same sum, embedded as (3, 3) with F_zz = 1, then
sigma_i, eps_p,i and P_i = J sigma_i F_i^-T at t_n+1 from the state at t_n, and the same force sum
f_i = V_i sum_j V_j (P_i G_ij - P_j G_ji) with the in-plane block of P. The reported strain energy is
the internal work stored and dissipated, U = sum_i V_i (J_i sigma_i : C^-1 : sigma_i / 2 + D_i),
D_i the accumulated plastic dissipation per unit reference volume, so K + U - W stays constant.
A rigid wall (``contact``, ``meshverify.solid.wall.RigidWall``) acts on x = X + u after each drift.

In 1D (a bar) F, E, S and P are scalars and S = E_Young E (no Poisson effect).

Updated-Lagrangian (Gray, Monaghan & Swift 2001), at the current positions x = X + u:

    drho_i/dt = sum_j m_j (v_i - v_j) . grad W_ij,
    dS_i/dt   = 2 mu (D_i - tr(D_i)/2 I) + S_i Omega_i^T + Omega_i S_i     (Jaumann rate, 2D),
    p_i = c0^2 (rho_i - rho0) + p_init,  c0^2 = K / rho0,  sigma_i = -p_i I + S_i,
    dv_i/dt = sum_j m_j (sigma_i / rho_i^2 + sigma_j / rho_j^2) . grad W_ij      (+ effects),

with grad v_i = sum_j (m_j / rho_j)(v_j - v_i) (x) grad W_ij, D and Omega its symmetric and skew
parts, K = lam + mu the 2D bulk modulus (so small strains give the plane linear elasticity of
the material). Effects, each its own pair loop, run only when declared:

- artificial viscosity (Monaghan 1992): -m_j Pi_ij grad W_ij, Pi_ij = (-alpha c mu_ij +
  beta mu_ij^2) / rho_ij for approaching pairs, mu_ij = h v_ij.x_ij / (r_ij^2 + 0.01 h^2);
- artificial stress (Monaghan 2000; Gray et al. 2001): m_j (R_i + R_j) f_ij^n . grad W_ij,
  f_ij = W(r_ij) / W(dx), R_i = -epsilon sigma'_k / rho_i^2 on the principal directions with
  tensile principal stress sigma'_k > 0, zero in compression.

grad W_ij = dW/dr (x_i - x_j) / r is the gradient at x_i. Shapes: positions and fields (n, 2),
stress (n, 2, 2); pairs in CSR form (indptr (n + 1,), cols (nnz,)).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..kernels import SPH_KERNEL_CODES, sph_kernel, sph_shape_scalar, sph_support
from ..neighbors import find_pairs
from ..solid.j2 import J2_BLOCK, j2_point

__all__ = ["TotalLagrangian", "UpdatedLagrangian", "KERNEL_CODES"]

KERNEL_CODES = SPH_KERNEL_CODES
_shape = sph_shape_scalar  # the shared compiled kernel (meshverify.kernels)


# ---- compiled pair loops -----------------------------------------------------------------------
@njit(cache=True, inline="always")
def _rel(xi: np.ndarray, xj: np.ndarray, box: np.ndarray, periodic: bool) -> tuple[float, float]:
    dx, dy = xi[0] - xj[0], xi[1] - xj[1]
    if periodic:
        dx -= box[0] * np.rint(dx / box[0])
        dy -= box[1] * np.rint(dy / box[1])
    return dx, dy


@njit(cache=True, inline="always")
def _defgrad_at(i, indptr, cols, G, sgn, V, u):
    """The in-plane deformation gradient of particle i, F_i = I + sum_j V_j (S_ij u_j - u_i) (x) G_ij
    (S_ij = diag(sgn_ij, 1): a mirror neighbour's u_x is reversed), as (F00, F01, F10, F11): the one
    sum of the elastic and the plastic kernels."""
    F00, F01, F10, F11 = 1.0, 0.0, 0.0, 1.0
    for k in range(indptr[i], indptr[i + 1]):
        j = cols[k]
        d0, d1 = V[j] * (sgn[k] * u[j, 0] - u[i, 0]), V[j] * (u[j, 1] - u[i, 1])
        F00 += d0 * G[k, 0]
        F01 += d0 * G[k, 1]
        F10 += d1 * G[k, 0]
        F11 += d1 * G[k, 1]
    return F00, F01, F10, F11


@njit(parallel=True, cache=True)
def _tl_forces(indptr, cols, G, rev, sgn, V, u, lam, mu, S0, f_out, F_out, P_out):
    """Total-Lagrangian forces f_out (n, 2), deformation gradients F_out and first Piola
    stresses P_out (n, 2, 2); returns the strain energy."""
    n = len(V)
    w = np.zeros(n)
    for i in prange(n):
        F00, F01, F10, F11 = _defgrad_at(i, indptr, cols, G, sgn, V, u)
        E00 = 0.5 * (F00 * F00 + F10 * F10 - 1.0)
        E11 = 0.5 * (F01 * F01 + F11 * F11 - 1.0)
        E01 = 0.5 * (F00 * F01 + F10 * F11)
        tr = E00 + E11
        S00 = S0[0, 0] + lam * tr + 2.0 * mu * E00
        S11 = S0[1, 1] + lam * tr + 2.0 * mu * E11
        S01 = S0[0, 1] + 2.0 * mu * E01
        F_out[i, 0, 0], F_out[i, 0, 1], F_out[i, 1, 0], F_out[i, 1, 1] = F00, F01, F10, F11
        P_out[i, 0, 0] = F00 * S00 + F01 * S01
        P_out[i, 0, 1] = F00 * S01 + F01 * S11
        P_out[i, 1, 0] = F10 * S00 + F11 * S01
        P_out[i, 1, 1] = F10 * S01 + F11 * S11
        w[i] = V[i] * (S0[0, 0] * E00 + S0[1, 1] * E11 + 2.0 * S0[0, 1] * E01 + 0.5 * lam * tr * tr
                       + mu * (E00 * E00 + E11 * E11 + 2.0 * E01 * E01))
    for i in prange(n):
        f0, f1 = 0.0, 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = cols[k]
            r = rev[k]
            a0, a1 = G[k, 0], G[k, 1]
            b0, b1 = G[r, 0], G[r, 1]
            f0 += V[j] * (P_out[i, 0, 0] * a0 + P_out[i, 0, 1] * a1 - P_out[j, 0, 0] * b0 - P_out[j, 0, 1] * b1)
            f1 += V[j] * (P_out[i, 1, 0] * a0 + P_out[i, 1, 1] * a1 - P_out[j, 1, 0] * b0 - P_out[j, 1, 1] * b1)
        f_out[i, 0] = V[i] * f0
        f_out[i, 1] = V[i] * f1
    return w.sum()


@njit(parallel=True, cache=True)
def _tl_defgrad(indptr, cols, G, V, u, F_out):
    """Plane-strain deformation gradients F_out (n, 3, 3) of a particle set without mirror pairs: the
    in-plane block ``_defgrad_at``, F_zz = 1, no out-of-plane shear (the deformation-gradient half of
    the J2 kernel, for its tests)."""
    n = len(V)
    sgn = np.ones(len(cols))
    for i in prange(n):
        F00, F01, F10, F11 = _defgrad_at(i, indptr, cols, G, sgn, V, u)
        F_out[i, 0, 0], F_out[i, 0, 1], F_out[i, 0, 2] = F00, F01, 0.0
        F_out[i, 1, 0], F_out[i, 1, 1], F_out[i, 1, 2] = F10, F11, 0.0
        F_out[i, 2, 0], F_out[i, 2, 1], F_out[i, 2, 2] = 0.0, 0.0, 1.0


@njit(cache=True, inline="always")
def _tl_force_of(i, indptr, cols, G, rev, sgn, V, P, f_out):
    f0, f1 = 0.0, 0.0
    for k in range(indptr[i], indptr[i + 1]):
        j = cols[k]
        r = rev[k]
        a0, a1 = G[k, 0], G[k, 1]
        b0, b1 = G[r, 0], G[r, 1]
        f0 += V[j] * (P[i, 0, 0] * a0 + P[i, 0, 1] * a1 - sgn[k] * (P[j, 0, 0] * b0 + P[j, 0, 1] * b1))
        f1 += V[j] * (P[i, 1, 0] * a0 + P[i, 1, 1] * a1 - P[j, 1, 0] * b0 - P[j, 1, 1] * b1)
    f_out[i, 0] = V[i] * f0
    f_out[i, 1] = V[i] * f1


@njit(parallel=True, cache=True)
def _tl_forces_from_P(indptr, cols, G, rev, sgn, V, P, f_out):
    """f_i = V_i sum_j V_j (P_i G_ij - S_ij P_j G_ji) with the in-plane block of P (n, 3, 3), S_ij =
    diag(sgn_ij, 1) (sgn = -1 on the pairs with a mirror image, see ``TotalLagrangian``); f_out (n, 2)."""
    for i in prange(len(V)):
        _tl_force_of(i, indptr, cols, G, rev, sgn, V, P, f_out)


@njit(cache=True, error_model="numpy")
def _tl_plastic_block(b, indptr, cols, G, sgn, V, u, F_p, F_c, sig, ep, lam, mu, sy, hard, P, D, dis_p, dis_c,
                      scratch):
    """Particles of block b: F_c from u (``_defgrad_at``), the J2 update from (F_p, sig, ep), the
    accumulated dissipation; returns the block's stored elastic energy sum V J sigma:C^-1:sigma / 2."""
    n = len(V)
    E = mu * (3.0 * lam + 2.0 * mu) / (lam + mu)
    nu = lam / (2.0 * (lam + mu))
    w = 0.0
    for i in range(b * J2_BLOCK, min(n, (b + 1) * J2_BLOCK)):
        F00, F01, F10, F11 = _defgrad_at(i, indptr, cols, G, sgn, V, u)
        F_c[i, 0, 0], F_c[i, 0, 1], F_c[i, 0, 2] = F00, F01, 0.0
        F_c[i, 1, 0], F_c[i, 1, 1], F_c[i, 1, 2] = F10, F11, 0.0
        F_c[i, 2, 0], F_c[i, 2, 1], F_c[i, 2, 2] = 0.0, 0.0, 1.0
        j2_point(i, F_p, F_c, sig, ep, lam, mu, sy, hard, P, D, scratch)
        dis_c[i] = dis_p[i] + D[i]
        ss = 0.0
        for a in range(3):
            for c in range(3):
                ss += sig[i, a, c] * sig[i, a, c]
        tr = sig[i, 0, 0] + sig[i, 1, 1] + sig[i, 2, 2]
        w += V[i] * (F00 * F11 - F01 * F10) * ((1.0 + nu) * ss - nu * tr * tr) / (2.0 * E)
    return w


@njit(parallel=True, cache=True, error_model="numpy")
def _tl_plastic_forces(indptr, cols, G, rev, sgn, V, u, F_p, F_c, sig, ep, lam, mu, sy, hard, P, D, dis_p,
                       dis_c, f_out):
    """Total-Lagrangian J2 step (plane strain): deformation gradients F_c (n, 3, 3) from u, the shared
    point update (``meshverify.solid.j2.j2_point``) from the state (F_p, sig, ep) at t_n (sig and ep
    overwritten with t_n+1; they come in as copies of the state at t_n), P (n, 3, 3), dissipation D
    (n,) and dis_c = dis_p + D, then the forces f_out (n, 2); returns the stored elastic energy.
    Small sets (one block of J2_BLOCK particles or 16 blocks) run without a parallel region."""
    # no array expressions here: under parallel=True each would be a parallel region of its own
    n = len(V)
    nblk = (n + J2_BLOCK - 1) // J2_BLOCK
    total = 0.0
    if nblk <= 16:
        scratch = np.empty((9, 3, 3))
        for b in range(nblk):
            total += _tl_plastic_block(b, indptr, cols, G, sgn, V, u, F_p, F_c, sig, ep, lam, mu, sy, hard, P, D,
                                       dis_p, dis_c, scratch)
        for i in range(n):
            _tl_force_of(i, indptr, cols, G, rev, sgn, V, P, f_out)
        return total
    w = np.empty(nblk)
    for b in prange(nblk):
        scratch = np.empty((9, 3, 3))
        w[b] = _tl_plastic_block(b, indptr, cols, G, sgn, V, u, F_p, F_c, sig, ep, lam, mu, sy, hard, P, D, dis_p,
                                 dis_c, scratch)
    for i in prange(n):
        _tl_force_of(i, indptr, cols, G, rev, sgn, V, P, f_out)
    for b in range(nblk):
        total += w[b]
    return total


@njit(cache=True)
def _min_stretch_ratio(F):
    """min_i s_min(F_i) / sqrt(J_i) over the in-plane blocks of F (n, 3, 3); s_min the smaller
    singular value, J the determinant (the current spacing over the reference one, divided by the
    growth sqrt(J) of the wave speed sqrt((lam + 2 mu) J / rho0) of a hypoelastic material)."""
    best = np.inf
    for i in range(F.shape[0]):
        a, b, c, d = F[i, 0, 0], F[i, 0, 1], F[i, 1, 0], F[i, 1, 1]
        J = a * d - b * c
        if not J > 0.0:
            return 0.0
        t = 0.5 * (a * a + b * b + c * c + d * d)  # s_min^2 = t - sqrt(t^2 - J^2)
        smin2 = J * J / (t + np.sqrt(max(t * t - J * J, 0.0)))
        r = np.sqrt(smin2 / J)
        if r < best:
            best = r
    return best


@njit(parallel=True, cache=True)
def _ul_kernel(indptr, cols, x, box, periodic, code, alpha, h, W_out, dW_out):
    """Kernel values (nnz,) and gradients at x_i (nnz, 2) for the candidate pairs at positions x."""
    n = len(indptr) - 1
    for i in prange(n):
        for k in range(indptr[i], indptr[i + 1]):
            dx, dy = _rel(x[i], x[cols[k]], box, periodic)
            r = np.sqrt(dx * dx + dy * dy)
            f, df = _shape(code, r / h)
            W_out[k] = alpha * f
            if r > 0.0:
                g = alpha * df / (h * r)
                dW_out[k, 0], dW_out[k, 1] = g * dx, g * dy
            else:
                dW_out[k, 0], dW_out[k, 1] = 0.0, 0.0


@njit(parallel=True, cache=True)
def _ul_rates(indptr, cols, dW, m, rho, v, L_out, drho_out):
    """Velocity gradients L_out (n, 2, 2) and density rates drho_out (n,)."""
    n = len(m)
    for i in prange(n):
        L00, L01, L10, L11, dr = 0.0, 0.0, 0.0, 0.0, 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = cols[k]
            vol = m[j] / rho[j]
            d0, d1 = v[j, 0] - v[i, 0], v[j, 1] - v[i, 1]
            L00 += vol * d0 * dW[k, 0]
            L01 += vol * d0 * dW[k, 1]
            L10 += vol * d1 * dW[k, 0]
            L11 += vol * d1 * dW[k, 1]
            dr -= m[j] * (d0 * dW[k, 0] + d1 * dW[k, 1])
        L_out[i, 0, 0], L_out[i, 0, 1], L_out[i, 1, 0], L_out[i, 1, 1] = L00, L01, L10, L11
        drho_out[i] = dr


@njit(parallel=True, cache=True)
def _ul_stress_forces(indptr, cols, dW, m, rho, sigma, a_out):
    """a_i = sum_j m_j (sigma_i / rho_i^2 + sigma_j / rho_j^2) . grad W_ij."""
    n = len(m)
    for i in prange(n):
        a0, a1 = 0.0, 0.0
        ri = 1.0 / (rho[i] * rho[i])
        for k in range(indptr[i], indptr[i + 1]):
            j = cols[k]
            rj = 1.0 / (rho[j] * rho[j])
            s00 = sigma[i, 0, 0] * ri + sigma[j, 0, 0] * rj
            s01 = sigma[i, 0, 1] * ri + sigma[j, 0, 1] * rj
            s11 = sigma[i, 1, 1] * ri + sigma[j, 1, 1] * rj
            a0 += m[j] * (s00 * dW[k, 0] + s01 * dW[k, 1])
            a1 += m[j] * (s01 * dW[k, 0] + s11 * dW[k, 1])
        a_out[i, 0] = a0
        a_out[i, 1] = a1


@njit(parallel=True, cache=True)
def _ul_viscosity(indptr, cols, dW, x, v, m, rho, box, periodic, h, c0, alpha, beta, a_out):
    """Adds -sum_j m_j Pi_ij grad W_ij (Monaghan's artificial viscosity) to a_out."""
    n = len(m)
    for i in prange(n):
        a0, a1 = 0.0, 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = cols[k]
            dx, dy = _rel(x[i], x[j], box, periodic)
            vx, vy = v[i, 0] - v[j, 0], v[i, 1] - v[j, 1]
            vr = vx * dx + vy * dy
            if vr < 0.0:
                mu_ij = h * vr / (dx * dx + dy * dy + 0.01 * h * h)
                pi = (-alpha * c0 * mu_ij + beta * mu_ij * mu_ij) / (0.5 * (rho[i] + rho[j]))
                a0 -= m[j] * pi * dW[k, 0]
                a1 -= m[j] * pi * dW[k, 1]
        a_out[i, 0] += a0
        a_out[i, 1] += a1


@njit(parallel=True, cache=True)
def _ul_artificial_stress(indptr, cols, dW, W, m, R, w_dp, n_exp, a_out):
    """Adds sum_j m_j (R_i + R_j) f_ij^n . grad W_ij, f_ij = W_ij / W(dx), to a_out."""
    n = len(m)
    for i in prange(n):
        a0, a1 = 0.0, 0.0
        for k in range(indptr[i], indptr[i + 1]):
            if W[k] == 0.0:  # a candidate beyond the support
                continue
            j = cols[k]
            f = W[k] / w_dp
            fn = 1.0
            for _ in range(n_exp):  # integer power: much cheaper than pow()
                fn *= f
            r00, r01, r11 = R[i, 0, 0] + R[j, 0, 0], R[i, 0, 1] + R[j, 0, 1], R[i, 1, 1] + R[j, 1, 1]
            a0 += m[j] * fn * (r00 * dW[k, 0] + r01 * dW[k, 1])
            a1 += m[j] * fn * (r01 * dW[k, 0] + r11 * dW[k, 1])
        a_out[i, 0] += a0
        a_out[i, 1] += a1


@njit(parallel=True, cache=True)
def _ul_update(L, S, rho, drho, mu, step):
    """Jaumann update S += step (2 mu (D - tr D / 2 I) + S Omega^T + Omega S), rho += step drho."""
    n = len(rho)
    for i in prange(n):
        d00, d11 = L[i, 0, 0], L[i, 1, 1]
        d01 = 0.5 * (L[i, 0, 1] + L[i, 1, 0])
        w01 = 0.5 * (L[i, 0, 1] - L[i, 1, 0])  # Omega = [[0, w01], [-w01, 0]]
        half_tr = 0.5 * (d00 + d11)
        s00, s01, s11 = S[i, 0, 0], S[i, 0, 1], S[i, 1, 1]
        # (S Omega^T + Omega S): 00 -> 2 w01 s01, 11 -> -2 w01 s01, 01 -> w01 (s11 - s00)
        S[i, 0, 0] = s00 + step * (2.0 * mu * (d00 - half_tr) + 2.0 * w01 * s01)
        S[i, 1, 1] = s11 + step * (2.0 * mu * (d11 - half_tr) - 2.0 * w01 * s01)
        S[i, 0, 1] = s01 + step * (2.0 * mu * d01 + w01 * (s11 - s00))
        S[i, 1, 0] = S[i, 0, 1]
        rho[i] += step * drho[i]


@njit(parallel=True, cache=True)
def _ul_art_tensor(sigma, rho, eps, R):
    """R_i = Q diag(r_k) Q^T with r_k = -eps sigma_k / rho_i^2 for principal stresses sigma_k > 0."""
    n = len(rho)
    for i in prange(n):
        a, b, c = sigma[i, 0, 0], sigma[i, 0, 1], sigma[i, 1, 1]
        mean, rad = 0.5 * (a + c), np.sqrt(0.25 * (a - c) ** 2 + b * b)
        theta = 0.5 * np.arctan2(2.0 * b, a - c)  # principal direction of the larger stress
        cs, sn = np.cos(theta), np.sin(theta)
        s1, s2 = mean + rad, mean - rad
        inv = eps / (rho[i] * rho[i])
        r1 = -inv * s1 if s1 > 0.0 else 0.0
        r2 = -inv * s2 if s2 > 0.0 else 0.0
        R[i, 0, 0] = r1 * cs * cs + r2 * sn * sn
        R[i, 1, 1] = r1 * sn * sn + r2 * cs * cs
        R[i, 0, 1] = (r1 - r2) * cs * sn
        R[i, 1, 0] = R[i, 0, 1]


@njit(parallel=True, cache=True)
def _tl_forces_1d(indptr, cols, G, rev, V, u, E, f_out, F_out, P_out):
    """1D total-Lagrangian forces: F = 1 + sum V_j (u_j - u_i) G_ij, S = E (F^2 - 1) / 2, P = F S."""
    n = len(V)
    w = np.zeros(n)
    for i in prange(n):
        F = 1.0
        for k in range(indptr[i], indptr[i + 1]):
            j = cols[k]
            F += V[j] * (u[j, 0] - u[i, 0]) * G[k, 0]
        e = 0.5 * (F * F - 1.0)
        F_out[i, 0, 0] = F
        P_out[i, 0, 0] = F * E * e
        w[i] = V[i] * 0.5 * E * e * e
    for i in prange(n):
        f = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = cols[k]
            f += V[j] * (P_out[i, 0, 0] * G[k, 0] - P_out[j, 0, 0] * G[rev[k], 0])
        f_out[i, 0] = V[i] * f
    return w.sum()


# ---- models ------------------------------------------------------------------------------------
def _reverse(indptr: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Index of pair (j, i) for every pair (i, j) of a symmetric CSR pair list."""
    n = len(indptr) - 1
    key = rows * n + cols
    order = np.argsort(key)
    rkey = cols * n + rows
    pos = np.searchsorted(key[order], rkey)
    return order[pos].astype(np.int64)


class _Base:
    """Shared by both formulations: particles X (n, 2), volumes V (n,), density rho0, material."""

    def __init__(self, X: np.ndarray, V: np.ndarray, rho0: float, lam: float, mu: float, h: float,
                 kernel: str, box: tuple[float, float] | None):
        self.X = np.ascontiguousarray(X, float)
        self.V = np.ascontiguousarray(V, float)
        self.rho0 = float(rho0)
        self.mass = self.rho0 * self.V
        self.lam, self.mu, self.h = float(lam), float(mu), float(h)
        self.kernel = kernel
        self.code = KERNEL_CODES[kernel]
        self.alpha = float(sph_kernel(kernel, np.zeros(1), 1.0, 2)[0][0]) / float(
            _shape_np(self.code, 0.0)) / self.h ** 2
        self.box = np.asarray(box if box is not None else (1.0, 1.0), float)
        self.periodic = box is not None
        self.c_p = float(np.sqrt((self.lam + 2 * self.mu) / self.rho0))

    def critical_dt(self) -> float:
        """CFL estimate h / c_p (c_p = sqrt((lam + 2 mu) / rho), the P-wave speed)."""
        return self.h / self.c_p


def _shape_np(code: int, q: float) -> float:
    return _shape(code, q)[0]


def _correction_inverse(A: np.ndarray, X: np.ndarray, h: float) -> np.ndarray:
    """Inverse of the Randles-Libersky / Bonet-Lok correction matrices A (n, d, d); a particle whose
    neighbours do not span the plane (too few within the kernel's support, e.g. a body only a particle
    or two thick) has a singular A, which is a diagnosis, not a LinAlgError."""
    det = np.linalg.det(A)
    scale = np.abs(A).reshape(len(A), -1).max(axis=1) ** A.shape[1]
    bad = ~(np.abs(det) > 1e-10 * scale)
    if bad.any():
        from ..errors import SolveError

        k = int(np.flatnonzero(bad)[0])
        raise SolveError(
            f"sph: the corrected-gradient matrix of {int(bad.sum())} particle(s) is singular (first: particle {k} at "
            f"{np.round(X[k], 6).tolist()}): their neighbours within the support do not span the plane, the body is "
            f"too thin for the spacing or h = {h:.4g}; use a smaller nodes.spacing or method.gradient = 'plain'")
    return np.linalg.inv(A)


class TotalLagrangian(_Base):
    """Total-Lagrangian SPH with corrected gradients (see the module docstring).

    ``S0``: prestress (2, 2), second Piola-Kirchhoff, e.g. sigma0 I for the tension block.
    ``critical_dt`` is sharp: 2 / omega_max of the linearised operator, from power iteration.

    ``plasticity = (yield_stress, hardening)``: J2 plane strain instead of St Venant-Kirchhoff (2D
    only; lam, mu are then the 3D Lame constants), state advanced whenever ``forces`` is called at a
    later time than the last call (a repeated call at the same time re-evaluates the same step, a
    call at t = 0 starts from the unstressed reference). ``wall``: a ``RigidWall`` applied to
    x = X + u after each drift (``post_drift``, which the integrator calls); ``effect(name)``: the
    context manager that times a declared effect (``ctx.effect``), or None.
    """

    def __init__(self, X, V, rho0, lam, mu, h, kernel="cubic_spline", box=None, S0=None, gradient="corrected",
                 plasticity=None, wall=None, effect=None, mirror_x=None):
        super().__init__(X, V, rho0, lam, mu, h, kernel, box)
        self.S0 = np.zeros((2, 2)) if S0 is None else np.asarray(S0, float)
        self.dim = self.X.shape[1]
        self.mirror_x = None if mirror_x is None else float(mirror_x)
        self._plasticity_declared = plasticity is not None  # timed as the effect only then
        self._t_last = 0.0  # time of the last force evaluation (the wall's step)
        if self.mirror_x is not None:
            if self.dim != 2 or self.periodic:
                raise ValueError("a symmetry plane (mirror_x) needs a 2D, non-periodic particle set")
            if plasticity is None:  # the mirror pairs live in the J2 loop: elastic = hypoelastic there
                plasticity = (np.inf, 0.0)
            self._mirror_pairs(kernel, gradient)
        else:
            pairs = find_pairs(self.X, self.X, sph_support(kernel) * self.h,
                               boxsize=tuple(self.box) if box else None)
            self.indptr, self.cols = pairs.indptr, pairs.cols
            rel = self.X[pairs.rows] - self.X[pairs.cols]
            if self.periodic:
                rel -= self.box * np.rint(rel / self.box)
            W, dWdr = sph_kernel(kernel, pairs.dist, self.h, self.dim)
            with np.errstate(invalid="ignore", divide="ignore"):
                dW = np.where(pairs.dist[:, None] > 0, dWdr[:, None] * rel / pairs.dist[:, None], 0.0)
            if gradient == "corrected":
                vdw = self.V[pairs.cols][:, None] * dW
                A = np.add.reduceat((-rel)[:, :, None] * vdw[:, None, :], self.indptr[:-1], axis=0)  # (n, 2, 2)
                Ainv_T = np.swapaxes(_correction_inverse(A, self.X, self.h), 1, 2)
                dW = np.einsum("kab,kb->ka", Ainv_T[pairs.rows], dW)
            self.G = np.ascontiguousarray(dW)
            self.rev = _reverse(self.indptr, pairs.rows, pairs.cols)
            self.sgn = np.ones(len(self.cols))
        n, d = len(self.X), self.dim
        self._f, self._F, self._P = np.zeros((n, d)), np.zeros((n, d, d)), np.zeros((n, d, d))
        self._dt_crit: float | None = None
        self.effect = effect
        self.plasticity = None
        if plasticity is not None:
            if d != 2:
                raise ValueError("total-Lagrangian SPH plasticity is plane strain (2D) only")
            self._init_plasticity(*plasticity)
        self.wall = wall
        if wall is not None:  # only then does the integrator see a post-drift constraint
            self.post_drift = self._post_drift

    def _mirror_pairs(self, kernel: str, gradient: str) -> None:
        """Pairs with the particles and with their mirror images X' = (2 x_s - X_0, X_1) in the plane
        x = x_s (a symmetry plane): a mirror neighbour j' carries u_j' = (-u_j0, u_j1) and P_j' = M P_j M,
        M = diag(-1, 1). ``cols`` index real particles, ``sgn`` (nnz,) is -1 on mirror pairs, and
        ``rev`` maps (i, j') to (j, i'), so the force sum stays -dU/du of the real particles' energy:
        f_i = V_i sum_k V_j (P_i G_k - S_k P_j G_rev(k)), S_k = M on mirror pairs."""
        radius = sph_support(kernel) * self.h
        Xm = self.X.copy()
        Xm[:, 0] = 2.0 * self.mirror_x - Xm[:, 0]
        real, mirr = find_pairs(self.X, self.X, radius), find_pairs(self.X, Xm, radius)
        rows = np.concatenate([real.rows, mirr.rows])
        cols = np.concatenate([real.cols, mirr.cols])
        dist = np.concatenate([real.dist, mirr.dist])
        flag = np.concatenate([np.zeros(len(real.rows), np.int64), np.ones(len(mirr.rows), np.int64)])
        order = np.argsort(rows, kind="stable")
        rows, cols, dist, flag = rows[order], cols[order], dist[order], flag[order]
        n = len(self.X)
        self.indptr = np.zeros(n + 1, np.int64)
        self.indptr[1:] = np.cumsum(np.bincount(rows, minlength=n))
        self.cols = np.ascontiguousarray(cols)
        rel = self.X[rows] - np.where(flag[:, None] == 1, Xm[cols], self.X[cols])
        W, dWdr = sph_kernel(kernel, dist, self.h, 2)
        with np.errstate(invalid="ignore", divide="ignore"):
            dW = np.where(dist[:, None] > 0, dWdr[:, None] * rel / dist[:, None], 0.0)
        if gradient == "corrected":
            vdw = self.V[cols][:, None] * dW
            A = np.add.reduceat((-rel)[:, :, None] * vdw[:, None, :], self.indptr[:-1], axis=0)
            dW = np.einsum("kab,kb->ka", np.swapaxes(_correction_inverse(A, self.X, self.h), 1, 2)[rows], dW)
        self.G = np.ascontiguousarray(dW)
        key = (rows * n + cols) * 2 + flag
        srt = np.argsort(key)
        self.rev = srt[np.searchsorted(key[srt], (cols * n + rows) * 2 + flag)].astype(np.int64)
        self.sgn = np.where(flag == 1, -1.0, 1.0)

    # ---- J2 plasticity -------------------------------------------------------------------------
    def _init_plasticity(self, yield_stress: float, hardening: float) -> None:
        n = len(self.X)
        self.plasticity = (float(yield_stress), float(hardening))
        eye = np.broadcast_to(np.eye(3), (n, 3, 3))
        sig0 = np.zeros((n, 3, 3))
        sig0[:, :2, :2] = self.S0  # the prestress, Cauchy = second Piola-Kirchhoff at F = I
        # committed state (time t_c) and the state of the step before (t_p), from which a call at
        # t_c is re-evaluated; the "before" state starts as the unstressed reference
        self._Fc, self._Fp = eye.copy(), eye.copy()
        self._sig_c, self._sig_p = sig0.copy(), sig0.copy()
        self._ep_c, self._ep_p = np.zeros(n), np.zeros(n)
        self._dis_c, self._dis_p = np.zeros(n), np.zeros(n)  # accumulated dissipation per ref. volume
        self._P3 = np.zeros((n, 3, 3))
        self._D = np.zeros(n)
        self._t_c = 0.0
        self._elastic_c = 0.0

    def _plastic_forces(self, u, t):
        if t > self._t_c:  # a new step: the committed state becomes the start of the step
            for a, b in ((self._Fp, self._Fc), (self._sig_p, self._sig_c), (self._ep_p, self._ep_c),
                         (self._dis_p, self._dis_c)):
                np.copyto(a, b)
            self._t_c = t
        elif t < self._t_c:
            raise ValueError(f"total-Lagrangian plasticity: forces at t = {t!r} before the last step "
                             f"({self._t_c!r}); the material state only moves forward")
        np.copyto(self._sig_c, self._sig_p)
        np.copyto(self._ep_c, self._ep_p)
        sy, hard = self.plasticity
        self._elastic_c = float(_tl_plastic_forces(
            self.indptr, self.cols, self.G, self.rev, self.sgn, self.V, u, self._Fp, self._Fc, self._sig_c, self._ep_c,
            self.lam, self.mu, sy, hard, self._P3, self._D, self._dis_p, self._dis_c, self._f))
        self._F[:] = self._Fc[:, :2, :2]
        self._P[:] = self._P3[:, :2, :2]
        return self._elastic_c + float(self.V @ self._dis_c)

    @property
    def eps_p(self) -> np.ndarray:
        """Equivalent plastic strain (n,) at the last force evaluation (zeros without plasticity)."""
        return self._ep_c.copy() if self.plasticity is not None else np.zeros(len(self.X))

    @property
    def dissipation(self) -> np.ndarray:
        """Accumulated plastic dissipation per unit reference volume (n,) (zeros without plasticity)."""
        return self._dis_c.copy() if self.plasticity is not None else np.zeros(len(self.X))

    def energies(self) -> dict[str, float]:
        """Elastic stored and plastically dissipated energy of the last force evaluation."""
        if self.plasticity is None:
            return {}
        return {"elastic": self._elastic_c, "plastic_dissipation": float(self.V @ self._dis_c)}

    # ---- rigid wall ----------------------------------------------------------------------------
    def _post_drift(self, u, v, t):
        """Rigid-wall constraint on x = X + u and v after a drift, in place (see ``RigidWall``)."""
        x = self.X + u
        dt = t - self._t_last
        if self.effect is not None:
            with self.effect("contact"):
                self.wall.enforce(x, v, self.mass, dt, t)
        else:
            self.wall.enforce(x, v, self.mass, dt, t)
        np.subtract(x, self.X, out=u)

    def forces(self, u, v, t, dt):
        from ..dynamics import Forces

        self._t_last = t
        if self.plasticity is not None:
            u = np.ascontiguousarray(u)
            if self.effect is not None and self._plasticity_declared:
                with self.effect("plasticity"):
                    energy = self._plastic_forces(u, t)
            else:
                energy = self._plastic_forces(u, t)
            return Forces(self._f.copy(), None, energy)
        if self.dim == 1:  # a bar: lam + 2 mu is then Young's modulus (see solve)
            energy = _tl_forces_1d(self.indptr, self.cols, self.G, self.rev, self.V, np.ascontiguousarray(u),
                                   self.lam + 2 * self.mu, self._f, self._F, self._P)
            return Forces(self._f.copy(), None, float(energy))
        energy = _tl_forces(self.indptr, self.cols, self.G, self.rev, self.sgn, self.V, np.ascontiguousarray(u),
                            self.lam, self.mu, self.S0, self._f, self._F, self._P)
        return Forces(self._f.copy(), None, float(energy))

    def stress(self) -> np.ndarray:
        """Cauchy stress sigma = P F^T / det F of the last force evaluation, (n, dim, dim)
        (with plasticity: the in-plane block of the updated Cauchy stress)."""
        if self.plasticity is not None:
            return self._sig_c[:, :2, :2].copy()
        F, P = self._F, self._P
        J = np.linalg.det(F)
        return np.einsum("nab,ncb->nac", P, F) / J[:, None, None]

    def _elastic_forces(self, u):
        """Internal forces at u of the elastic model, a new array (n, dim): St Venant-Kirchhoff, or with
        plasticity one hypoelastic step from rest (no yield) on scratch arrays, so that the stable
        step never touches the plastic state."""
        if self.plasticity is None:
            return self.forces(u, u, 0.0, 0.0).internal
        n = len(self.X)
        sig = np.zeros((n, 3, 3))
        sig[:, :2, :2] = self.S0
        f = np.zeros((n, 2))
        _tl_plastic_forces(self.indptr, self.cols, self.G, self.rev, self.sgn, self.V, np.ascontiguousarray(u),
                           np.broadcast_to(np.eye(3), (n, 3, 3)).copy(), np.zeros((n, 3, 3)), sig, np.zeros(n),
                           self.lam, self.mu, np.inf, 0.0, np.zeros((n, 3, 3)), np.zeros(n), np.zeros(n),
                           np.zeros(n), f)
        return f

    def critical_dt(self, free: np.ndarray | None = None) -> float:
        """2 / omega_max, omega_max^2 the largest eigenvalue of M^-1 K (K the stiffness at u = 0)
        by 60 power iterations with finite-difference products K w = -(f(eps w) - f(0)) / eps.

        With plasticity the step follows the deformation (for the variable step of ``integrate``):
        dt_0 min_i s_min(F_i) / sqrt(J_i), s_min the smaller in-plane stretch, since the reference
        tangent dP/dF of the hypoelastic update grows like J / s_min^2 in the compressed direction."""
        if self._dt_crit is not None and self.plasticity is not None:
            return self._dt_crit * float(_min_stretch_ratio(self._Fc))
        if self._dt_crit is None:
            rng = np.random.default_rng(0)
            w = rng.standard_normal(self.X.shape)
            f0 = self._elastic_forces(np.zeros_like(w))
            lam_max = 0.0
            for _ in range(60):
                w /= np.linalg.norm(w)
                eps = 1e-7 * self.h
                kw = -(self._elastic_forces(eps * w) - f0) / eps / self.mass[:, None]
                lam_max = float(np.sum(w * kw))
                w = kw
            self._dt_crit = 2.0 / np.sqrt(lam_max) if lam_max > 0 else super().critical_dt()
        return self._dt_crit


class UpdatedLagrangian(_Base):
    """Updated-Lagrangian SPH of Gray, Monaghan & Swift (2001) (see the module docstring).

    ``p_init``: initial pressure (-sigma0 for a uniform biaxial stress sigma0). Effects are given
    as callables returning context managers (``ctx.effect``), or None when not declared:
    ``viscosity = (alpha, beta)``, ``art_stress = (epsilon, n)``. Neighbour candidates are
    searched within support h + skin and rebuilt only when a particle has moved skin / 2.
    """

    def __init__(self, X, V, rho0, lam, mu, h, kernel="cubic_spline", box=None, p_init=0.0,
                 viscosity=None, art_stress=None, spacing=None, effect=None, skin=0.5):
        super().__init__(X, V, rho0, lam, mu, h, kernel, box)
        n = len(self.X)
        self.K = self.lam + self.mu
        self.c0 = float(np.sqrt(self.K / self.rho0))
        self.p_init = float(p_init)
        self.rho = np.full(n, self.rho0)
        self.S = np.zeros((n, 2, 2))
        self.viscosity, self.art_stress = viscosity, art_stress
        self.effect = effect
        self.skin = skin * self.h
        self.spacing = float(spacing if spacing is not None else np.sqrt(self.V.mean()))
        self._t = 0.0
        self._x_built = None
        self.rebuilds = 0
        self._L = np.zeros((n, 2, 2))
        self._drho = np.zeros(n)
        self._a = np.zeros((n, 2))
        self.sigma = np.zeros((n, 2, 2))
        self._R = np.zeros((n, 2, 2))

    def _neighbours(self, x: np.ndarray) -> None:
        if self._x_built is not None and np.max(np.abs(x - self._x_built)) < 0.5 * self.skin:
            return
        radius = sph_support(self.kernel) * self.h + self.skin
        pairs = find_pairs(x, x, radius, boxsize=tuple(self.box) if self.periodic else None)
        self.indptr, self.cols = pairs.indptr, pairs.cols
        self._W = np.zeros(len(self.cols))
        self._dW = np.zeros((len(self.cols), 2))
        self._x_built = x.copy()
        self.rebuilds += 1

    def _sigma(self) -> np.ndarray:
        p = self.c0 ** 2 * (self.rho - self.rho0) + self.p_init
        sig = self.S.copy()
        sig[:, 0, 0] -= p
        sig[:, 1, 1] -= p
        return sig

    def forces(self, u, v, t, dt):
        from ..dynamics import Forces

        x = self.X + u
        if self.periodic:
            x = np.mod(x, self.box)
        self._neighbours(x)
        _ul_kernel(self.indptr, self.cols, x, self.box, self.periodic, self.code, self.alpha, self.h,
                   self._W, self._dW)
        v = np.ascontiguousarray(v)
        if t > self._t:  # advance density and stress with v at the half step (velocity Verlet)
            step = t - self._t
            _ul_rates(self.indptr, self.cols, self._dW, self.mass, self.rho, v, self._L, self._drho)
            _ul_update(self._L, self.S, self.rho, self._drho, self.mu, step)
            self._t = t
        self.sigma = self._sigma()
        _ul_stress_forces(self.indptr, self.cols, self._dW, self.mass, self.rho, self.sigma, self._a)
        if self.viscosity is not None:
            with self.effect("artificial_viscosity"):
                _ul_viscosity(self.indptr, self.cols, self._dW, x, v, self.mass, self.rho, self.box, self.periodic,
                              self.h, self.c0, self.viscosity[0], self.viscosity[1], self._a)
        if self.art_stress is not None:
            with self.effect("artificial_stress"):
                eps, n_exp = self.art_stress
                R = self._R
                _ul_art_tensor(self.sigma, self.rho, float(eps), R)
                w_dp = self.alpha * _shape_np(self.code, self.spacing / self.h)
                _ul_artificial_stress(self.indptr, self.cols, self._dW, self._W, self.mass, R, w_dp,
                                      int(n_exp), self._a)
        return Forces(self.mass[:, None] * self._a, None, self.strain_energy())

    def strain_energy(self) -> float:
        """sum_i V_i (S:S / (4 mu) + (p - p_init)^2 / (2 K)) - p_init * (volume change)."""
        dp = self.c0 ** 2 * (self.rho - self.rho0)
        vol = self.mass / self.rho
        elastic = np.einsum("nab,nab->n", self.S, self.S) / (4 * self.mu) + dp ** 2 / (2 * self.K)
        return float(np.sum(vol * elastic) - self.p_init * (vol.sum() - self.V.sum()))
