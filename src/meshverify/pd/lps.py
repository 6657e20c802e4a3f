"""The linear peridynamic solid (LPS; Silling, Epton, Weckner, Xu & Askari 2007; the plane version of
Le, Silling, Bond & Mitchell 2014), ``method.model = "lps"``: ordinary state-based, any Poisson's
ratio, 2D and 3D, constant influence function.

In d = 2 or 3 dimensions (formulas and the lattice factor a_fix in ``meshverify.pd.models``)::

    m_i = sum_j |xi|^2 w_ij,   theta_i = (d / m_i) sum_j |xi| e_ij w_ij,   e^d = e - theta |xi| / d,
    t_ij = A_i theta_i |xi| + B_i e^d_ij,   A_i = d k / m_i,   B_i = alpha_i = a_d mu / m_i * a_fix,
    W_i = k/2 theta_i^2 + B_i/2 sum_j w_ij (e^d_ij)^2,

with k = k' (2D) or K (3D), a_2 = 8, a_3 = 15. Linearised: Theta = P E with P[i, b] = d |xi_b| w_b / m_i,
D = E - diag(|xi| / d) R Theta (R picks the owner of each bond), K = Theta^T diag(V k) Theta +
D^T diag(V_i alpha_i w_b) D.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .bonds import BondFamily
from .compiled import lps_dilatation_kernel, lps_force_kernel
from .models import (
    Breaking,
    ForceState,
    Lattice,
    PDMaterial,
    PDModel,
    extension_operator,
    interior_stencil,
    register_model,
)

__all__ = ["LPS"]

#: per dimension: the coefficient a_d of alpha = a_d mu / m, and a_fix(m, dev_a), which makes the
#: interior stencil's deviatoric energy of diag(1, -1[, 0]) the continuum's 2 mu (alpha/2 dev_a = 2 mu)
_ALPHA = {2: (8.0, lambda m, dev_a: 0.5 * m / dev_a), 3: (15.0, lambda m, dev_a: 4.0 * m / (15.0 * dev_a))}


class LPS(PDModel):
    """LPS. ``params``: ``wvol`` (nb,) w_b = beta V_j, ``inv_m`` (n,) 1/m_i, ``bulk`` (n,) k, ``A``, ``B`` (n,)."""

    name = "lps"
    label = "LPS"
    description = "linear peridynamic solid (any nu)"
    dimensions = frozenset({2, 3})

    @classmethod
    def build(cls, material: PDMaterial, lattice: Lattice) -> LPS:
        bonds, dim = lattice.bonds, material.dim
        st = interior_stencil(lattice.dx, bonds.delta, lattice.options["volume_correction"], dim=dim)
        a_d, fix = _ALPHA[dim]
        a_fix = fix(st["m"], st["dev_a"])
        wvol = bonds.volume * material.cell_factor
        inv_m = 1.0 / np.bincount(bonds.owner, bonds.length**2 * wvol, minlength=bonds.n_particles)
        k = material.bulk
        params = {"model": cls.name, "wvol": wvol, "inv_m": inv_m, "bulk": np.full(bonds.n_particles, k),
                  "A": float(dim) * k * inv_m, "B": a_d * material.mu * inv_m * a_fix}
        which = "LPS 3D, K" if dim == 3 else "LPS, k'"
        return cls(params, f"{which} = {k:.6g}, mu = {material.mu:.6g}, alpha rescaled by {a_fix:.5f} "
                           "(the interior stencil reproduces mu for deviatoric strains along the lattice axes)")

    def new_state(self, bonds: BondFamily, dim: int, breaking: Breaking | None = None) -> ForceState:
        state = ForceState.of(bonds, dim, breaking)
        state.work["theta"] = np.zeros(bonds.n_particles)
        return state

    def forces(self, x: np.ndarray, u: np.ndarray, state: ForceState) -> tuple[np.ndarray, np.ndarray]:
        p, theta, breaking = self.params, state.work["theta"], state.breaking is not None
        intact, breakable, s0 = state.flags
        lps_dilatation_kernel(x.shape[1], breaking)(x, u, state.indptr, state.indices, p["wvol"], p["inv_m"],
                                                    theta, intact, breakable, s0)
        lps_force_kernel(x.shape[1], breaking)(x, u, state.indptr, state.indices, p["wvol"], p["A"], p["B"],
                                               theta, intact, state.f, state.w)
        state.w += 0.5 * p["bulk"] * theta**2
        return state.f, state.w

    def fields(self, state: ForceState) -> dict[str, np.ndarray]:
        return {"dilatation": state.work["theta"].copy()}

    def _dilatation_operator(self, x: np.ndarray, bonds: BondFamily, w: np.ndarray) -> sp.csr_matrix:
        """P (n, nb): theta = P e, P[i, b] = d |xi_b| w_b / m_i."""
        dil = float(x.shape[1])
        return sp.csr_matrix((dil * bonds.length * w * self.params["inv_m"][bonds.owner],
                              (bonds.owner, np.arange(bonds.n_bonds))), shape=(len(x), bonds.n_bonds))

    def stiffness(self, x: np.ndarray, bonds: BondFamily, volume: np.ndarray,
                  intact: np.ndarray | None = None) -> sp.csr_matrix:
        p = self.params
        E = extension_operator(x, bonds, intact)
        owner, dil = bonds.owner, float(x.shape[1])
        w = p["wvol"] if intact is None else p["wvol"] * intact
        Theta = self._dilatation_operator(x, bonds, w) @ E
        if dil == 3.0 and intact is None:
            # R^T diag(W |xi| / d) E = diag(V alpha m / d^2) Theta (W = V_i alpha_i w_b), so that
            # D^T W D = E^T W E - Theta^T diag(V alpha m / d^2) Theta: no (nb, n dim) product with the family
            # of every bond's owner (about 100 nnz per bond row in 3D)
            Wd = volume[owner] * p["B"][owner] * w
            corr = volume * p["B"] / (p["inv_m"] * dil * dil)
            Kb = Theta.T @ sp.diags(volume * p["bulk"] - corr) @ Theta
            return sp.csr_matrix(E.T @ sp.diags(Wd) @ E + Kb)
        R = sp.csr_matrix((np.ones(bonds.n_bonds), (np.arange(bonds.n_bonds), owner)), shape=(bonds.n_bonds, len(x)))
        D = E - sp.diags(bonds.length / dil) @ (R @ Theta)
        Kb = Theta.T @ sp.diags(volume * p["bulk"]) @ Theta
        Kd = D.T @ sp.diags(volume[owner] * p["B"][owner] * w) @ D
        return sp.csr_matrix(Kb + Kd)

    def linear_fields(self, x: np.ndarray, bonds: BondFamily, u: np.ndarray) -> dict[str, np.ndarray]:
        ext = extension_operator(x, bonds) @ u.ravel()
        p, dil = self.params, float(x.shape[1])  # theta = (d / m) sum |xi| e w
        return {"dilatation": dil * p["inv_m"] * np.bincount(bonds.owner, bonds.length * ext * p["wvol"],
                                                             minlength=len(x))}


register_model(LPS)
