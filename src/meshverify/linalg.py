"""The one sparse direct solve shared by every method (FEM reference and meshfree alike)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["direct_solve", "have_pardiso", "superlu_ordering"]


def have_pardiso() -> bool:
    try:
        import pypardiso  # noqa: F401
    except ImportError:
        return False
    return True


#: SuperLU column orderings by the matrix's mean nonzeros per row (``superlu_ordering``)
COLAMD_BELOW, COLAMD_ABOVE = 30.0, 400.0


def superlu_ordering(A: sp.spmatrix) -> str:
    """SuperLU's ``permc_spec`` for a symmetric matrix, by its mean nonzeros per row r = nnz / n:
    COLAMD for r < 30 (low-order FEM) and r > 400 (RKPM on graded nodes), MMD on A^T + A between
    (RKPM on uniform nodes).

    Measured (factor + solve, seconds, MMD / COLAMD; issue 15): FEM P1 on poisson_sine, r = 5.9,
    15 376 dofs 1.08 / 0.074 and 63 001 dofs 118 / 0.43 (MMD's ordering time is pathological on
    these meshes); RKPM SCNI on the plate with a hole, r = 882, 13 608 dofs 72.5 / 24.3; RKPM SCNI
    on the Timoshenko beam, r = 135, 116 402 dofs 20.2 / 63.3. A rule on r, not on size: r is a
    property of the stencil (element order, support, grading) that a small model shares with a
    large one. The thresholds sit between the measured r; a matrix between them whose timing
    disagrees is the case to add to that list."""
    n = max(A.shape[0], 1)
    r = A.nnz / n
    return "COLAMD" if (r < COLAMD_BELOW or r > COLAMD_ABOVE) else "MMD_AT_PLUS_A"


def direct_solve(A: sp.spmatrix, b: np.ndarray, backend: str = "auto") -> np.ndarray:
    """x = A^-1 b for a sparse symmetric system.

    backend "auto": MKL PARDISO (nested-dissection ordering, both cores) when the optional
    package pypardiso is installed, else SuperLU with the column ordering ``superlu_ordering``
    picks for this matrix. "superlu" forces the latter.
    """
    if backend in ("auto", "pardiso") and have_pardiso():
        import pypardiso

        return pypardiso.spsolve(sp.csr_matrix(A), np.asarray(b, float))
    A = sp.csc_matrix(A)
    lu = spla.splu(A, permc_spec=superlu_ordering(A))
    return lu.solve(np.asarray(b, float))
