"""The compiled peridynamic bond loops, written once for 2 and 3 components, with and without breaking.

Each kernel is one Python source, compiled by a factory for a dimension ``dim`` (2 or 3) and a
``breaking`` flag that are *compile-time constants* (closure variables, which numba freezes like
globals). The component loop is written out to three components in ``_bond``, the third one behind
``if dim == 3``; LLVM removes that branch, and in 2D the zero third component (0 * 0, a + 0, folded
under the ``nsz`` flag), so the 2D variant computes what the former 2D kernel did and the 3D variant
what the former 3D one did. Measured against the ten hand-written kernels they replace: PMB forces
and energies, LPS dilatations, broken bonds and whole explicit fracture runs bit-identical in 2D and
3D; the LPS force pass without breaking differs by <= 6e-16 of the largest force (it has no intact
test any more, so LLVM unrolls and reassociates its bond sum; 1.3-2 times faster on one thread), the
other variants run at the same speed (within 2 %, one thread). Without ``breaking`` the variant has
no stretch test and never reads ``intact`` / ``breakable`` / ``s0`` (pass the ``NO_FLAGS``
placeholders).

PMB (bond-based; formulas in ``meshverify.pd.models``)::

    f_i = sum_b coef_b s_b (xi + eta) / |xi + eta|,   w_i = 1/4 sum_b coef_b s_b^2 |xi|,   s = e / |xi|

LPS (state-based), two passes::

    theta_i = (d / m_i) sum_b |xi| e_b w_b,
    f_i = sum_b (t_ij + t_ji) w_b (xi + eta) / |xi + eta|,   t_ij = A_i theta_i |xi| + B_i (e - theta_i |xi| / d),
    w_i = B_i / 2 sum_b w_b (e - theta_i |xi| / d)^2   (the caller adds k'/2 theta_i^2)

Breaking (the fracture effect): an intact bond (both ends breakable) whose stretch exceeds s0 breaks
for ever (``intact[b] = 0``, never set back); PMB tests every bond in the force pass (branch-free:
the bond's term is multiplied by its flag), LPS in the dilatation pass, and the LPS force pass skips
the broken bonds.

Arrays: x, u (n, dim) float64 (C order; a 1D model pads y = 0), indptr (n + 1,), indices (nb,) int32
or int64, coef / wvol (nb,), f (n, dim) and w, theta, inv_m, A, B (n,) float64, intact (nb,) uint8,
breakable (n,) uint8, s0 float. Every particle sums its own bonds in parallel (numba prange; each
bond is stored from both ends), so there is no scatter and no atomic; the particle order must be
spatially coherent (``meshverify.particles``' lattice order). |xi| is recomputed from x (cheaper than
reading it: the loops are memory-bound), and the extension is e = (2 xi.eta + eta.eta) /
(|xi + eta| + |xi|), free of the cancellation of |xi + eta| - |xi| at small strains.

A new model's bond loop is one more factory here, decorated with ``@_variants``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache

import numpy as np
from numba import njit, prange

__all__ = ["pmb_kernel", "lps_dilatation_kernel", "lps_force_kernel", "NO_FLAGS", "DIMENSIONS"]

#: numbers of components the kernels are compiled for (the 1D bar runs the 2D ones padded)
DIMENSIONS = (2, 3)

#: fastmath without the no-NaN / no-Inf assumptions, so that a blown-up state stays non-finite for the
#: stability monitor: reassociation (the order of a particle's bond sum), contraction (FMA),
#: reciprocals, no signed zeros (which also folds the absent third component of the 2D variant)
_FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}

#: ``intact`` / ``breakable`` placeholder for the variants without breaking (never read)
NO_FLAGS = np.ones(1, np.uint8)


@njit(inline="always", fastmath=_FASTMATH)
def _bond(x, u, i, j, dim):
    """Deformed bond d = xi + eta (components d0, d1, d2; d2 = 0 unless dim == 3), |xi|, |xi + eta| and
    the extension |xi + eta| - |xi| as (2 xi.eta + eta.eta) / (|xi + eta| + |xi|)."""
    e0 = x[j, 0] - x[i, 0]
    e1 = x[j, 1] - x[i, 1]
    h0 = u[j, 0] - u[i, 0]
    h1 = u[j, 1] - u[i, 1]
    e2 = 0.0
    h2 = 0.0
    if dim == 3:
        e2 = x[j, 2] - x[i, 2]
        h2 = u[j, 2] - u[i, 2]
    d0 = e0 + h0
    d1 = e1 + h1
    d2 = e2 + h2
    L = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    r = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    ext = (2.0 * (e0 * h0 + e1 * h1 + e2 * h2) + h0 * h0 + h1 * h1 + h2 * h2) / (r + L)
    return d0, d1, d2, L, r, ext


@njit(inline="always")
def _store(f, i, fx, fy, fz, dim):
    """f[i] = (fx, fy[, fz]): the components the kernel has."""
    f[i, 0] = fx
    f[i, 1] = fy
    if dim == 3:
        f[i, 2] = fz


def _variants(factory: Callable[[int, bool], Callable]) -> Callable[[int, bool], Callable]:
    """``factory(dim, breaking)`` memoised and checked: one compiled variant per (dim, breaking)."""

    @cache
    def variant(dim: int, breaking: bool) -> Callable:
        if dim not in DIMENSIONS:
            raise ValueError(f"peridynamic kernels are compiled for {DIMENSIONS} components, not {dim}")
        return factory(int(dim), bool(breaking))

    variant.__doc__ = factory.__doc__
    variant.__name__ = factory.__name__
    return variant


@_variants
def pmb_kernel(dim: int, breaking: bool) -> Callable:
    """PMB forces ``kernel(x, u, indptr, indices, coef, f, w, intact, breakable, s0)``: f (n, dim), w (n,)."""

    @njit(parallel=True, cache=True, fastmath=_FASTMATH)
    def pmb_forces(x, u, indptr, indices, coef, f, w, intact, breakable, s0):
        n = x.shape[0]
        for i in prange(n):
            fx = 0.0
            fy = 0.0
            fz = 0.0
            wi = 0.0
            bi = breakable[i] if breaking else 1
            for b in range(indptr[i], indptr[i + 1]):
                j = indices[b]
                d0, d1, d2, L, r, ext = _bond(x, u, i, j, dim)
                keep = 1
                if breaking:
                    keep = intact[b]
                    if keep and ext > s0 * L and bi and breakable[j]:
                        keep = 0
                        intact[b] = 0
                c = keep * coef[b] * ext / L
                cs = c / r
                fx += cs * d0
                fy += cs * d1
                fz += cs * d2
                wi += c * ext
            _store(f, i, fx, fy, fz, dim)
            w[i] = 0.25 * wi

    return pmb_forces


@_variants
def lps_dilatation_kernel(dim: int, breaking: bool) -> Callable:
    """LPS dilatation ``kernel(x, u, indptr, indices, wvol, inv_m, theta, intact, breakable, s0)``: theta (n,)."""
    dil = float(dim)

    @njit(parallel=True, cache=True, fastmath=_FASTMATH)
    def lps_dilatation(x, u, indptr, indices, wvol, inv_m, theta, intact, breakable, s0):
        n = x.shape[0]
        for i in prange(n):
            acc = 0.0
            for b in range(indptr[i], indptr[i + 1]):
                if breaking:
                    if intact[b] == 0:
                        continue
                j = indices[b]
                d0, d1, d2, L, r, e = _bond(x, u, i, j, dim)
                if breaking:
                    if e > s0 * L and breakable[i] and breakable[j]:
                        intact[b] = 0
                        continue
                acc += L * e * wvol[b]
            theta[i] = dil * inv_m[i] * acc

    return lps_dilatation


@_variants
def lps_force_kernel(dim: int, breaking: bool) -> Callable:
    """LPS forces ``kernel(x, u, indptr, indices, wvol, A, B, theta, intact, f, w)`` (with breaking: the
    intact bonds only): f (n, dim), w (n,) the deviatoric energy density."""
    inv_d = 1.0 / dim

    @njit(parallel=True, cache=True, fastmath=_FASTMATH)
    def lps_forces(x, u, indptr, indices, wvol, A, B, theta, intact, f, w):
        n = x.shape[0]
        for i in prange(n):
            fx = 0.0
            fy = 0.0
            fz = 0.0
            wd = 0.0
            for b in range(indptr[i], indptr[i + 1]):
                if breaking:
                    if intact[b] == 0:
                        continue
                j = indices[b]
                d0, d1, d2, L, r, e = _bond(x, u, i, j, dim)
                edi = e - inv_d * theta[i] * L
                edj = e - inv_d * theta[j] * L
                t = A[i] * theta[i] * L + B[i] * edi + A[j] * theta[j] * L + B[j] * edj
                c = t * wvol[b] / r
                fx += c * d0
                fy += c * d1
                fz += c * d2
                wd += wvol[b] * edi * edi
            _store(f, i, fx, fy, fz, dim)
            w[i] = 0.5 * B[i] * wd

    return lps_forces
