"""SPH kernel approximation and gradient operators (the forms of the seed), on particle pairs.

For particles x_i with volumes V_j = m_j / rho_j and a kernel W(r, h) (meshverify.kernels):

    <f>_i          = sum_j V_j W_ij f_j                                   (kernel sum)
    <f>_i^Shepard  = sum_j V_j W_ij f_j / sum_j V_j W_ij                  (reproduces constants)
    rho_i          = sum_j m_j W_ij                                       (summation density)
    plain          grad f_i = sum_j V_j grad W_ij f_j                     (poor: no consistency)
    corrected      grad f_i = sum_j V_j grad W_ij (f_j - f_i)             (exact for constants)
    RL / Bonet-Lok grad f_i = L_i sum_j V_j grad W_ij (f_j - f_i),
                   L_i = (sum_j V_j (x_j - x_i) (x) grad W_ij)^-1          (exact for linear fields)

with grad W_ij = dW/dr (x_i - x_j)/r, the gradient at x_i. SPH has no partition of unity:
sum_j V_j W_ij < 1 near free edges (Shepard restores it). References: Monaghan 1992; Randles &
Libersky 1996; Bonet & Lok 1999.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..kernels import sph_kernel, sph_support
from ..neighbors import PairList, find_pairs

__all__ = ["SPHPairs", "sph_pairs", "kernel_sum", "shepard", "density", "gradient", "GRADIENT_FORMS"]

GRADIENT_FORMS = ("plain", "corrected", "normalized")


@dataclass(frozen=True)
class SPHPairs:
    """Pairs (i, j) within the kernel support, with W_ij (nnz,) and grad_i W_ij (nnz, dim)."""

    pairs: PairList
    W: np.ndarray
    dW: np.ndarray
    x: np.ndarray
    volumes: np.ndarray


def sph_pairs(x: np.ndarray, volumes: np.ndarray, h: float, kernel: str = "cubic_spline") -> SPHPairs:
    """Kernel values and gradients for every particle pair (i itself included), x: (n, dim)."""
    x = np.atleast_2d(np.asarray(x, float))
    pairs = find_pairs(x, x, sph_support(kernel) * h)
    W, dWdr = sph_kernel(kernel, pairs.dist, h, x.shape[1])
    rel = x[pairs.rows] - x[pairs.cols]
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = np.where(pairs.dist[:, None] > 0, rel / pairs.dist[:, None], 0.0)
    return SPHPairs(pairs, W, dWdr[:, None] * unit, x, np.asarray(volumes, float))


def _rowsum(p: SPHPairs, values: np.ndarray) -> np.ndarray:
    """sum over each particle's pairs: values (nnz, ...) -> (n, ...); every particle pairs with
    itself, so no CSR segment is empty and one reduceat does it."""
    return np.add.reduceat(values, p.pairs.indptr[:-1], axis=0)


def kernel_sum(p: SPHPairs, f: np.ndarray | None = None) -> np.ndarray:
    """sum_j V_j W_ij f_j (f = 1: the partition-of-unity sum), f: (n,) or (n, c)."""
    vw = p.volumes[p.pairs.cols] * p.W
    if f is None:
        return _rowsum(p, vw)
    f = np.asarray(f, float)
    return _rowsum(p, vw.reshape(-1, *([1] * (f.ndim - 1))) * f[p.pairs.cols])


def shepard(p: SPHPairs, f: np.ndarray) -> np.ndarray:
    """Shepard-normalised kernel approximation of f."""
    s = kernel_sum(p)
    return kernel_sum(p, f) / s.reshape(-1, *([1] * (np.ndim(f) - 1)))


def density(p: SPHPairs, masses: np.ndarray) -> np.ndarray:
    """Summation density rho_i = sum_j m_j W_ij."""
    return _rowsum(p, np.asarray(masses, float)[p.pairs.cols] * p.W)


def gradient(p: SPHPairs, f: np.ndarray, form: str = "normalized") -> np.ndarray:
    """Gradient of a scalar (n,) -> (n, dim) or vector field (n, c) -> (n, c, dim)."""
    if form not in GRADIENT_FORMS:
        raise ValueError(f"gradient form {form!r}; allowed: {GRADIENT_FORMS}")
    f = np.asarray(f, float)
    scalar = f.ndim == 1
    F = f[:, None] if scalar else f
    rows, cols = p.pairs.rows, p.pairs.cols
    vdw = p.volumes[cols][:, None] * p.dW  # (nnz, dim)
    diff = F[cols] if form == "plain" else F[cols] - F[rows]  # (nnz, c)
    G = _rowsum(p, diff[:, :, None] * vdw[:, None, :])  # (n, c, dim)
    if form == "normalized":
        A = _rowsum(p, (p.x[cols] - p.x[rows])[:, :, None] * vdw[:, None, :])  # (n, dim, dim)
        # grad f = L G with L = A^-1 (A_ab = sum V (x_j - x_i)_a dW_b): G_c = A^T grad f_c
        G = np.linalg.solve(np.swapaxes(A, 1, 2)[:, None], G[..., None])[..., 0]
    return G[:, 0, :] if scalar else G
