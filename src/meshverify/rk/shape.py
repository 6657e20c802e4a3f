"""Reproducing-kernel shape functions and their first derivatives, for all points at once.

phi_I(x) = H^T(0) M^-1(x) H((x - x_I)/s) w_I(x),   w_I(x) = phi_a(|x - x_I| / a_I),
M(x)     = sum_I H((x - x_I)/s) H^T((x - x_I)/s) w_I(x),
with H the monomials up to ``order`` (1, x, y, x^2, xy, y^2, ...) and s a fixed length scale
(the nodal spacing) that keeps M well conditioned without changing phi. Derivatives are the exact
derivatives of this form (Chen et al. 1996):

d phi_I = (db^T H + b^T dH) w + b^T H dw,   b = M^-1 H(0),   db = -M^-1 dM b,
dM = sum_I (dH H^T + H dH^T) w + H H^T dw.

Everything is batched: one neighbour search (CSR pairs), moment matrices by segment sums, and
stacked small solves (numpy.linalg.solve on (m, nb, nb)). A moment matrix that is singular or
badly conditioned is an error naming the point, its neighbour count, the condition number and
the smallest support that works there. References: Liu, Jun & Zhang 1995; Chen, Pan, Wu & Liu
1996; RKPM2D (Huang, Wei, Chen et al. 2020).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import SolveError
from ..kernels import window
from ..neighbors import PairList, find_pairs

__all__ = ["monomial_exponents", "RKShape", "rk_shape_functions", "COND_LIMIT"]

#: largest acceptable condition number of the (scaled) moment matrix
COND_LIMIT = 1e10


def monomial_exponents(order: int) -> np.ndarray:
    """Exponents (nb, 2) of the 2D monomials of total degree <= order, by degree then x-power."""
    return np.array([(p - j, j) for p in range(order + 1) for j in range(p + 1)], dtype=int)


def _basis(d: np.ndarray, exps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """H(d) (k, nb) and dH/dd (k, nb, 2) for scaled offsets d (k, 2)."""
    dx, dy = d[:, 0:1], d[:, 1:2]
    ax, ay = exps[:, 0][None, :], exps[:, 1][None, :]
    H = dx**ax * dy**ay
    Hx = np.where(ax > 0, ax * dx ** np.maximum(ax - 1, 0), 0.0) * dy**ay
    Hy = dx**ax * np.where(ay > 0, ay * dy ** np.maximum(ay - 1, 0), 0.0)
    return H, np.stack([Hx, Hy], axis=2)


@dataclass(frozen=True)
class RKShape:
    """Shape functions at m points: ``phi`` (nnz,) and ``dphi`` (nnz, 2) on the CSR ``pairs``."""

    pairs: PairList
    phi: np.ndarray
    dphi: np.ndarray | None

    def matrix(self) -> sp.csr_matrix:
        """Sparse (m, n) matrix of phi_I(x_i): u_h(x_i) = (matrix() @ u)[i]."""
        p = self.pairs
        return sp.csr_matrix((self.phi, p.cols, p.indptr), shape=(p.n_points, p.n_nodes))

    def gradient_matrices(self) -> tuple[sp.csr_matrix, sp.csr_matrix]:
        """Sparse (m, n) matrices of d phi_I / dx and d phi_I / dy."""
        if self.dphi is None:
            raise ValueError("derivatives were not computed")
        p = self.pairs
        shape = (p.n_points, p.n_nodes)
        return (sp.csr_matrix((self.dphi[:, 0], p.cols, p.indptr), shape=shape),
                sp.csr_matrix((self.dphi[:, 1], p.cols, p.indptr), shape=shape))


def _segment_sum(values: np.ndarray, indptr: np.ndarray) -> np.ndarray:
    """Sum of rows of ``values`` within each CSR segment (all segments non-empty)."""
    return np.add.reduceat(values, indptr[:-1], axis=0)


def _condition(M: np.ndarray) -> np.ndarray:
    lam = np.linalg.eigvalsh(M)
    with np.errstate(divide="ignore"):
        return np.where(lam[:, 0] > 0, lam[:, -1] / np.maximum(lam[:, 0], 1e-300), np.inf)


def rk_shape_functions(
    points: np.ndarray,
    nodes: np.ndarray,
    support: np.ndarray | float,
    order: int = 1,
    window_name: str = "cubic_bspline",
    derivatives: bool = True,
    scale: float | None = None,
    chunk: int = 100_000,
) -> RKShape:
    """RK shape functions of ``nodes`` (n, 2) with support radii ``support`` (n,) or scalar,
    evaluated at ``points`` (m, 2). Returns an RKShape (values and, if asked, gradients)."""
    points = np.asarray(points, float)
    nodes = np.asarray(nodes, float)
    a = np.broadcast_to(np.asarray(support, float), (len(nodes),)).copy()
    s = float(scale if scale is not None else np.median(a))
    exps = monomial_exponents(order)
    nb = len(exps)
    pairs = find_pairs(points, nodes, a)
    counts = pairs.counts
    if np.any(counts < nb):
        i = int(np.argmin(counts))
        _raise_singular(points, nodes, a, i, int(counts[i]), np.inf, order, window_name, s)

    phi = np.empty(len(pairs.rows))
    dphi = np.empty((len(pairs.rows), 2)) if derivatives else None
    wfun = window(window_name)
    # process in chunks of points so that (nnz, nb, nb) temporaries stay small
    bounds = np.arange(0, len(points), chunk).tolist() + [len(points)]
    for p0, p1 in zip(bounds[:-1], bounds[1:], strict=False):
        q0, q1 = pairs.indptr[p0], pairs.indptr[p1]
        rows = pairs.rows[q0:q1] - p0
        cols = pairs.cols[q0:q1]
        indptr = pairs.indptr[p0:p1 + 1] - q0
        diff = points[p0:p1][rows] - nodes[cols]  # (k, 2) x_i - x_I
        H, dH = _basis(diff / s, exps)
        dH /= s
        z = pairs.dist[q0:q1] / a[cols]
        w, dwdz = wfun(z)
        M = _segment_sum(H[:, :, None] * H[:, None, :] * w[:, None, None], indptr)
        cond = _condition(M)
        bad = cond > COND_LIMIT
        if np.any(bad):
            i = int(np.flatnonzero(bad)[np.argmax(cond[bad])])
            _raise_singular(points, nodes, a, p0 + i, int(counts[p0 + i]), float(cond[i]), order,
                            window_name, s)
        e1 = np.zeros((len(M), nb, 1))
        e1[:, 0, 0] = 1.0
        b = np.linalg.solve(M, e1)[:, :, 0]  # (mc, nb)
        bH = np.einsum("kj,kj->k", b[rows], H)
        phi[q0:q1] = bH * w
        if derivatives:
            r = pairs.dist[q0:q1]
            with np.errstate(invalid="ignore", divide="ignore"):
                unit = np.where(r[:, None] > 0, diff / r[:, None], 0.0)
            dw = (dwdz / a[cols])[:, None] * unit  # (k, 2)
            for k in range(2):
                dM = _segment_sum(
                    (dH[:, :, None, k] * H[:, None, :] + H[:, :, None] * dH[:, None, :, k]) * w[:, None, None]
                    + H[:, :, None] * H[:, None, :] * dw[:, k, None, None],
                    indptr,
                )
                db = -np.linalg.solve(M, np.einsum("mij,mj->mi", dM, b)[:, :, None])[:, :, 0]
                dphi[q0:q1, k] = (
                    np.einsum("kj,kj->k", db[rows], H) * w
                    + np.einsum("kj,kj->k", b[rows], dH[:, :, k]) * w
                    + bH * dw[:, k]
                )
    return RKShape(pairs, phi, dphi)


def _raise_singular(points, nodes, a, i, count, cond, order, window_name, s) -> None:
    """Diagnose a bad moment matrix at point i and find the smallest support factor that works."""
    x = points[i:i + 1]
    works = None
    for factor in 1.05 ** np.arange(1, 60):
        try:
            rk_shape_functions(x, nodes, a * factor, order, window_name, derivatives=False, scale=s)
        except SolveError:
            continue
        works = factor
        break
    hint = (f"; it works here with supports scaled by {works:.2f} (e.g. method.support x {works:.2f})"
            if works else "")
    need = len(monomial_exponents(order))
    raise SolveError(
        f"RK moment matrix is singular or badly conditioned at point ({x[0, 0]:.6g}, {x[0, 1]:.6g}): "
        f"{count} neighbours within the support (order {order} needs at least {need} in general "
        f"position), condition number {cond:.3g} > {COND_LIMIT:.0e}{hint}"
    )
