"""The one sparse direct solve shared by every method (FEM reference and meshfree alike)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["direct_solve", "have_pardiso"]


def have_pardiso() -> bool:
    try:
        import pypardiso  # noqa: F401
    except ImportError:
        return False
    return True


def direct_solve(A: sp.spmatrix, b: np.ndarray, backend: str = "auto") -> np.ndarray:
    """x = A^-1 b for a sparse symmetric system.

    backend "auto": MKL PARDISO (nested-dissection ordering, both cores) when the optional
    package pypardiso is installed, else SuperLU with minimum-degree ordering on A^T + A (for
    symmetric matrices about 2x faster than the default COLAMD). "superlu" forces the latter.
    """
    if backend in ("auto", "pardiso") and have_pardiso():
        import pypardiso

        return pypardiso.spsolve(sp.csr_matrix(A), np.asarray(b, float))
    lu = spla.splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A")
    return lu.solve(np.asarray(b, float))
