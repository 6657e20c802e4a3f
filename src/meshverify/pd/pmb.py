"""Bond-based peridynamics: the prototype microelastic brittle model (PMB; Silling 2000, Silling &
Askari 2005), ``method.model = "bond"``.

    f_i = sum_j c G_ij s_ij M_ij beta_ij V_j,   W_i = 1/4 sum_j c G_ij s_ij^2 |xi| beta_ij V_j,
    K = 1/2 E^T diag(V_i c_b / |xi|) E   (c_b = c G beta V_j per directed bond, E the extension operator),

with the micromodulus c and the critical stretch s0 of ``PDMaterial`` (formulas in
``meshverify.pd.models``) and the energy surface correction G_ij (``bonds.surface_factors``,
referenced to the continuum). Poisson's ratio is fixed: 1/3 in plane stress, 1/4 in plane strain
and 3D.

Stencil (lattice) correction, ``method.stencil_correction`` (2D): a central-force stencil on the square
lattice has C_1212 = C_1122 and, with the exact partial volumes at m = 3, C_1122 / C_1111 =
sum n_x^2 n_y^2 |xi| w / sum n_x^4 |xi| w = 0.3228 instead of the continuum's 1/3: its Poisson's
ratio is nu_eff = 0.3228 and, once the surface factors bring C_1111 to the continuum's, its Young's
modulus in x is E_eff = 1.0078 E (``interior_stencil``). These do not vanish under delta-refinement
at fixed m, so they are a floor of the error of every bond-based run (1.44 % relative nodal error
on the plate in tension). "none" (default) keeps the stencil as it is; "isotropic" multiplies every
bond by h(n) = a + b q, q = 4 n_x^2 n_y^2 in [0, 1], with (a, b) solving the two conditions that the
interior family's moments equal the continuum's, sum h n_x^4 |xi| w = pi delta^3 / 4 and
sum h n_x^2 n_y^2 |xi| w = pi delta^3 / 12: the interior stencil then has the continuum C_1111 and
C_1122 = C_1212 (nu_eff = 1/3 or 1/4 and E_eff = E exactly for every uniform strain whose principal
axes are the lattice axes, and for shear). h is a quadrature correction of the lattice, as the
LPS a_fix is (h -> 1 as m grows); it enters the surface factors (computed with h), the forces and
the stiffness; the critical stretch keeps its continuum value.

Stable step bound (Silling & Askari 2005): dt < sqrt(2 rho / max_i sum_j V_j c_ij / |xi|).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import SceneError
from .bonds import BondFamily, build_bonds, surface_factors
from .compiled import pmb_kernel
from .models import ForceState, Lattice, PDMaterial, PDModel, extension_operator, register_model

__all__ = ["BondBased", "isotropy_coefficients", "stencil_constants"]


def _interior_family(dx: float, delta: float, volume_correction: str):
    """Unit directions n (k, 2), lengths |xi| (k,) and volumes w (k,) of a full 2D family on the lattice."""
    k = int(np.ceil(delta / dx)) + 2
    g = np.arange(-k, k + 1) * dx
    X, Y = np.meshgrid(g, g, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel()])
    centre = int(np.argmin(np.linalg.norm(pts, axis=1)))
    fam = build_bonds(pts, dx, delta, volume_correction)
    sl = slice(fam.indptr[centre], fam.indptr[centre + 1])
    return (pts[fam.indices[sl]] - pts[centre]) / fam.length[sl, None], fam.length[sl], fam.volume[sl]


def isotropy_coefficients(dx: float, delta: float, volume_correction: str = "exact",
                          dim: int = 2) -> tuple[float, float]:
    """(a, b) of the isotropic stencil correction h = a + b 4 n_x^2 n_y^2 (module docstring), 2D only."""
    if dim != 2:
        raise SceneError("method.stencil_correction", "isotropic", '"none" outside 2D',
                         f"is implemented for 2D bond-based models, not {dim}D")
    n, r, w = _interior_family(dx, delta, volume_correction)
    q = 4.0 * n[:, 0] ** 2 * n[:, 1] ** 2
    u4, u22 = n[:, 0] ** 4 * r * w, n[:, 0] ** 2 * n[:, 1] ** 2 * r * w
    M = np.array([[u4.sum(), (q * u4).sum()], [u22.sum(), (q * u22).sum()]])
    a, b = np.linalg.solve(M, np.pi * delta**3 * np.array([0.25, 1.0 / 12.0]))
    return float(a), float(b)


def stencil_constants(dx: float, delta: float, volume_correction: str = "exact", stencil: str = "none",
                      nu: float = 1.0 / 3.0) -> dict[str, float]:
    """Effective constants of the interior 2D bond-based stencil, after the (continuum-referenced)
    surface factor g = C_1111 / C_1111^stencil of an interior particle: C_1122 / C_1111 = nu_eff and
    E_eff / E = (1 - nu_eff^2) / (1 - nu^2) (uniaxial stress along x; plane stress with nu = 1/3,
    plane strain with nu' = nu / (1 - nu) for nu = 1/4), and the raw stencil's C_1111 over the continuum's."""
    n, r, w = _interior_family(dx, delta, volume_correction)
    h = np.ones(len(r))
    if stencil == "isotropic":
        a, b = isotropy_coefficients(dx, delta, volume_correction)
        h = a + b * 4.0 * n[:, 0] ** 2 * n[:, 1] ** 2
    u4 = float(np.sum(h * n[:, 0] ** 4 * r * w))
    u22 = float(np.sum(h * n[:, 0] ** 2 * n[:, 1] ** 2 * r * w))
    nu_eff = u22 / u4
    return {"nu_eff": nu_eff, "E_eff/E": (1.0 - nu_eff**2) / (1.0 - nu**2),
            "C1111_raw/C1111": u4 / (0.25 * np.pi * delta**3)}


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
        H = np.ones(bonds.n_bonds)
        stencil = opts.get("stencil_correction", "none")
        if stencil == "isotropic":
            a, b = isotropy_coefficients(lattice.dx, bonds.delta, opts["volume_correction"], material.dim)
        G = np.ones(bonds.n_bonds)
        if opts["surface_correction"] == "energy":
            # factors of the family before the pre-cracks cut it: a crack face is a broken surface,
            # not an outer boundary (as for a crack grown by breaking bonds)
            whole = build_bonds(x, lattice.dx, bonds.delta, opts["volume_correction"]) if cracks else bonds
            w_own, w_vol, w_n = whole.owner, whole.volume * material.cell_factor, whole.direction(x)
            if stencil == "isotropic":
                w_vol = w_vol * (a + b * 4.0 * w_n[:, 0] ** 2 * w_n[:, 1] ** 2)

            def energy(k):
                return 0.25 * np.bincount(w_own, c * w_vol * w_n[:, k] ** 4 * whole.length, minlength=n)

            G = surface_factors(x, whole, energy, 0.5 * material.c11, lattice.image)
            if cracks:
                key_w = w_own * n + whole.indices
                G = G[np.searchsorted(key_w, bonds.owner * n + bonds.indices)]
        note = ""
        if stencil == "isotropic":
            nv = bonds.direction(x)
            H = a + b * 4.0 * nv[:, 0] ** 2 * nv[:, 1] ** 2
            note = f", isotropic stencil correction h = {a:.5f} + {b:.5f} q"
        params = {"model": cls.name, "coef": c * G * H * (bonds.volume * material.cell_factor), "c": c}
        return cls(params, f"bond-based PMB, c = {c:.6g}, surface factors G in [{G.min():.4f}, {G.max():.4f}]"
                   + note)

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
