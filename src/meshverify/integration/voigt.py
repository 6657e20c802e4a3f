"""Small-strain operators in Voigt form on blocked dofs, shared by the explicit operators of the
schemes (MSCNI's linear stabilisation) and their tests."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["elastic_D", "voigt_operators", "linear_stiffness"]


def elastic_D(E: float, nu: float, axisymmetric: bool) -> np.ndarray:
    """Small-strain elasticity in Voigt form, engineering shear.

    Plane strain (xx, yy, xy): [[l+2m, l, 0], [l, l+2m, 0], [0, 0, m]];
    axisymmetric (rr, zz, thth, rz): [[l+2m, l, l, 0], [l, l+2m, l, 0], [l, l, l+2m, 0], [0, 0, 0, m]],
    l = E nu / ((1+nu)(1-2nu)), m = E / (2(1+nu)) (the 3D Lame constants).
    """
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    mu = E / (2.0 * (1.0 + nu))
    if axisymmetric:
        D = np.full((4, 4), 0.0)
        D[:3, :3] = lam
        D[[0, 1, 2], [0, 1, 2]] = lam + 2 * mu
        D[3, 3] = mu
        return D
    return np.array([[lam + 2 * mu, lam, 0.0], [lam, lam + 2 * mu, 0.0], [0.0, 0.0, mu]])


def voigt_operators(Bx: sp.csr_matrix, By: sp.csr_matrix, hoop: sp.csr_matrix | None = None) -> list[sp.csr_matrix]:
    """Small-strain rows on blocked dofs [u_x(n), u_y(n)], each (q, 2n):
    plane [eps_xx, eps_yy, gamma_xy]; with ``hoop`` [eps_rr, eps_zz, eps_thth, gamma_rz]."""
    Z = sp.csr_matrix(Bx.shape)
    rows = [sp.hstack([Bx, Z]), sp.hstack([Z, By])]
    if hoop is not None:
        rows.append(sp.hstack([hoop, Z]))
    rows.append(sp.hstack([By, Bx]))
    return [r.tocsr() for r in rows]


def linear_stiffness(E_rows: list[sp.csr_matrix], weights: np.ndarray, D: np.ndarray) -> sp.csr_matrix:
    """K = sum_q w_q E_q^T D E_q = sum_ab D_ab E_a^T W E_b, shape (2n, 2n), by sparse products."""
    W = sp.diags(np.asarray(weights, float))
    WE = [W @ e for e in E_rows]
    K = None
    for a, ea in enumerate(E_rows):
        for b in range(len(E_rows)):
            if D[a, b] != 0.0:
                term = D[a, b] * (ea.T @ WE[b])
                K = term if K is None else K + term
    return sp.csr_matrix(K)
