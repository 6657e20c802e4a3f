"""Bond-based peridynamics: the prototype microelastic brittle model (PMB; Silling 2000, Silling &
Askari 2005), ``method.model = "bond"``.

    f_i = sum_j c G_ij s_ij M_ij beta_ij V_j,   W_i = 1/4 sum_j c G_ij s_ij^2 |xi| beta_ij V_j,
    K = 1/2 E^T diag(V_i c_b / |xi|) E   (c_b = c G beta V_j per directed bond, E the extension operator),

with the micromodulus c and the critical stretch s0 of ``PDMaterial`` (formulas in
``meshverify.pd.models``) and the energy surface correction G_ij (``bonds.surface_factors``,
referenced to the continuum). Poisson's ratio is fixed: 1/3 in plane stress, 1/4 in plane strain
and 3D. Stable step bound (Silling & Askari 2005): dt < sqrt(2 rho / max_i sum_j V_j c_ij / |xi|).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import SceneError
from .bonds import BondFamily, build_bonds, surface_factors
from .compiled import pmb_kernel
from .models import ForceState, Lattice, PDMaterial, PDModel, extension_operator, register_model

__all__ = ["BondBased"]


class BondBased(PDModel):
    """PMB. ``params``: ``coef`` (nb,) c G beta V_j per directed bond, ``c`` the micromodulus."""

    name = "bond"
    label = "bond-based"
    description = "bond-based PMB (nu fixed)"
    dimensions = frozenset({1, 2, 3})
    static_fracture = True

    @staticmethod
    def fixed_nu(material: PDMaterial) -> float:
        """The only Poisson's ratio the model represents: 1/3 in plane stress, 1/4 in plane strain and 3D."""
        return 1.0 / 3.0 if material.plane == "stress" and material.dim != 3 else 0.25

    @classmethod
    def check(cls, material: PDMaterial) -> None:
        super().check(material)
        if material.dim in (2, 3):
            fixed = cls.fixed_nu(material)
            where = "3D" if material.dim == 3 else f"plane {material.plane}"
            if abs(material.nu - fixed) > 1e-6:
                raise SceneError(
                    "material.nu", material.nu,
                    f"{fixed:.6g} (bond-based PD in {where} fixes Poisson's ratio at "
                    f"{'1/3' if fixed > 0.3 else '1/4'}); use method.model = \"lps\" for other values",
                    "cannot be represented by bond-based peridynamics")

    @classmethod
    def build(cls, material: PDMaterial, lattice: Lattice) -> BondBased:
        x, bonds, cracks, opts = lattice.x, lattice.bonds, lattice.cracks, lattice.options
        n = len(x)
        c = material.micromodulus
        G = np.ones(bonds.n_bonds)
        if opts["surface_correction"] == "energy":
            # factors of the family before the pre-cracks cut it: a crack face is a broken surface,
            # not an outer boundary (as for a crack grown by breaking bonds)
            whole = build_bonds(x, lattice.dx, bonds.delta, opts["volume_correction"]) if cracks else bonds
            w_own, w_vol, w_n = whole.owner, whole.volume * material.cell_factor, whole.direction(x)

            def energy(k):
                return 0.25 * np.bincount(w_own, c * w_vol * w_n[:, k] ** 4 * whole.length, minlength=n)

            G = surface_factors(x, whole, energy, 0.5 * material.c11, lattice.image)
            if cracks:
                key_w = w_own * n + whole.indices
                G = G[np.searchsorted(key_w, bonds.owner * n + bonds.indices)]
        params = {"model": cls.name, "coef": c * G * (bonds.volume * material.cell_factor), "c": c}
        return cls(params, f"bond-based PMB, c = {c:.6g}, surface factors G in [{G.min():.4f}, {G.max():.4f}]")

    def forces(self, x: np.ndarray, u: np.ndarray, state: ForceState) -> tuple[np.ndarray, np.ndarray]:
        kernel = pmb_kernel(x.shape[1], state.breaking is not None)
        kernel(x, u, state.indptr, state.indices, self.params["coef"], state.f, state.w, *state.flags)
        return state.f, state.w

    def stiffness(self, x: np.ndarray, bonds: BondFamily, volume: np.ndarray,
                  intact: np.ndarray | None = None) -> sp.csr_matrix:
        E = extension_operator(x, bonds, intact)
        k = 0.5 * volume[bonds.owner] * self.params["coef"] / bonds.length
        return sp.csr_matrix(E.T @ sp.diags(k) @ E)

    def bond_stiffness(self, bonds: BondFamily, volume: np.ndarray) -> np.ndarray:
        return volume[bonds.owner] * self.params["coef"] / bonds.length

    def step_bound(self, bonds: BondFamily, rho: float) -> tuple[str, float]:
        k = np.bincount(bonds.owner, self.params["coef"] / bonds.length, minlength=bonds.n_particles)
        return "Silling-Askari bound", float(np.sqrt(2.0 * rho / k.max()))


register_model(BondBased)
